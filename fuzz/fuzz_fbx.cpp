// dtx's own FBX record reader (src/read/assimp_fbx_tree.*), binary and ASCII:
// the tree is parsed from the bytes (no file, no Assimp), then every record's
// numbers are decoded (zlib arrays inflated) and every string's object name
// taken, as the reader does for the records it looks up.
#include <cstdint>
#include <string>

#include "dtx/error.h"
#include "read/assimp_fbx_tree.h"

namespace {

void walk(const dtx::fbx::Tree& tree, const dtx::fbx::Node& n) {
  for (const dtx::fbx::Property& p : n.props)
    if (p.type == 'S') (void)dtx::fbx::object_name(p.s);
  try {
    (void)tree.numbers(n);
  } catch (const dtx::Error&) {  // a bad array: the reader refuses the file; go on with the rest
  }
  for (const dtx::fbx::Node& c : n.children) walk(tree, c);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const dtx::fbx::Tree tree(std::string(reinterpret_cast<const char*>(data), size), "fuzz.fbx");
    walk(tree, tree.root());
  } catch (const dtx::Error&) {
  }
  return 0;
}
