#pragma once
// The FBX file's own record tree (binary or ASCII), for what Assimp 5.2 reads
// wrong or drops: take starts, inherit types, blend-shape channel weights.
// Only used after Assimp has accepted the file; a record that cannot be read
// is an InputError naming the file.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace dtx::fbx {

//! One property of a record: 'L' integer (all integer kinds), 'D' real
//! ('F', 'D'), 'S' string (also raw 'R'), 'B' bool ('C'), 'A' array.
struct Property {
  char type = 0;
  std::int64_t i = 0;
  double d = 0;
  std::string s;
  // arrays: binary ones decoded on demand (see Tree::numbers), ASCII ones here
  std::size_t at = 0;  //!< binary: offset of the array's header
  char element = 0;    //!< binary: 'f', 'd', 'l', 'i' or 'b'
  std::vector<double> values;  //!< ASCII arrays
  double number() const { return type == 'D' ? d : double(i); }
};

struct Node {
  std::string name;
  std::vector<Property> props;
  std::vector<Node> children;
  const Node* child(std::string_view n) const {
    for (const Node& c : children)
      if (c.name == n) return &c;
    return nullptr;
  }
};

//! The object name in a name property: binary "Name\0\1Class", ASCII "Class::Name".
std::string object_name(const std::string& s);

class Tree {
 public:
  //! Parses \p data (the whole file) as binary or ASCII FBX.
  //! \throw InputError (file: what is wrong) on a record that cannot be read
  Tree(std::string data, std::string file);
  const Node& root() const { return root_; }
  bool binary() const { return binary_; }
  //! A record's numbers: its array property, or (FBX 6 style) all its numeric
  //! properties. \throw InputError when a compressed array does not inflate
  //! to its declared size.
  std::vector<double> numbers(const Node& n) const;

 private:
  std::string data_, file_;
  bool binary_ = false;
  Node root_;
  void parse_binary();
  void parse_ascii();
  std::vector<double> decode(const Property& p, const std::string& record) const;
};

}  // namespace dtx::fbx
