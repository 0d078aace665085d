#pragma once
// Internal: appends buffer views and accessors to the single output buffer,
// held in memory or appended to a scratch file as it is made (a long clip's
// one target per frame: the buffer is never held whole).

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "dtx/asset.h"
#include "dtx/scratch_file.h"
#include "tinygltf.h"

namespace dtx {

int component_size(int component_type);  //!< bytes per glTF component (0 if unknown)
int component_count(int type);           //!< components per glTF element (0 if unknown)
int gltf_component_type(ComponentType c);  //!< TINYGLTF_COMPONENT_TYPE_* of c

//! How a delta (or any VEC3 vertex attribute) is stored.
struct DeltaFormat {
  int component_type = TINYGLTF_COMPONENT_TYPE_FLOAT;  //!< FLOAT, or SHORT/BYTE normalized
  bool allow_sparse = true;
  bool min_max = false;  //!< write exact min/max (required for POSITION)
};

struct DeltaResult {
  int accessor = -1;
  bool sparse = false;
  bool zero = false;  //!< all zero: no data written
};

class BufferBuilder {
 public:
  //! sink: where the bytes go (null: data(), in memory)
  explicit BufferBuilder(tinygltf::Model& model, detail::ScratchFile* sink = nullptr) : model_(model), sink_(sink) {}

  //! A new buffer view over a copy of bytes, started on a 4-byte boundary.
  int add_view(const unsigned char* bytes, std::size_t n, int target = 0, std::size_t stride = 0);

  //! An accessor over tightly packed element bytes. Vertex attributes
  //! (target ARRAY_BUFFER) get elements padded to 4-byte strides.
  int add_accessor(const std::vector<unsigned char>& packed, std::size_t count, int component_type, int type,
                   bool normalized, int target);

  //! Float accessor from rows (count by components), min/max optional and exact.
  int add_floats(const Eigen::MatrixXd& rows, int type, int target, bool min_max);

  //! Accessor of decoded values (count by components) stored as `format` says:
  //! floats as floats, integers rounded (normalized ones scaled from [0,1] /
  //! [-1,1]) and clamped to their type; min/max of the stored values optional.
  int add_values(const Eigen::MatrixXd& rows, int type, const AttributeFormat& format, int target, bool min_max);

  //! Index accessor (UNSIGNED_SHORT when every index fits below the restart
  //! value, else UNSIGNED_INT).
  int add_indices(const std::vector<std::uint32_t>& indices);

  //! VEC3 delta accessor (values already divided by any quantization scale,
  //! so normalized formats take them in [-1, 1]); sparse when allowed and smaller.
  DeltaResult add_delta(const Eigen::MatrixX3d& delta, const DeltaFormat& format);

  //! SCALAR float accessor (animation weights), sparse when allowed and smaller.
  DeltaResult add_scalars(const std::vector<float>& values, bool allow_sparse);
  //! The same for count floats all zero but the given (index, value) pairs,
  //! in increasing index order: held dense only if written dense (small).
  DeltaResult add_scalars(std::size_t count, const std::vector<std::pair<std::size_t, float>>& nonzero,
                          bool allow_sparse);
  //! Bytes add_scalars would take for count floats of which nonzero are not
  //! zero (the buffer, plus a sparse accessor's extra JSON).
  static std::size_t scalars_bytes(std::size_t count, std::size_t nonzero, bool allow_sparse);

  //! The buffer's bytes when held in memory (no sink).
  std::vector<unsigned char>& data() { return data_; }
  //! The buffer's length so far.
  std::size_t size() const { return sink_ ? sink_->size() : data_.size(); }

  //! From here on, add_delta's buffer views and accessors are not added to the
  //! model but kept as JSON text, one compact element a line (take_deferred()),
  //! numbered after the model's: a long clip's thousands of targets cost a
  //! line each, not a tinygltf object and its JSON tree. Nothing else may be
  //! added to the model's views and accessors afterwards (std::logic_error).
  void defer() { deferring_ = true; }
  struct Deferred {
    std::string views, accessors;  // one JSON element a line
    std::size_t view_count = 0, accessor_count = 0;
  };
  Deferred take_deferred() { return std::move(deferred_); }
  //! The first float of a deferred accessor that is not finite (the model's
  //! own accessors are checked from the buffer: check_output_finite).
  struct NonFinite {
    int accessor = -1;
    std::size_t element = 0;
    double value = 0;
  };
  const std::optional<NonFinite>& deferred_nonfinite() const { return nonfinite_; }

 private:
  // a's sparse part: count indices (of itype) and values, each a buffer view
  void make_sparse(tinygltf::Accessor& a, std::size_t count, const std::vector<unsigned char>& idx, int itype,
                   const std::vector<unsigned char>& val);
  // Adds accessor `a` (count, type and component set) holding `packed`
  // (count elements of `element` bytes): no data when all are zero, sparse
  // where that is smaller, else dense (rows padded to 4 bytes).
  DeltaResult finish(tinygltf::Accessor a, const unsigned char* packed, std::size_t element,
                     const std::vector<std::size_t>& nonzero, bool allow_sparse, int target);

  // appends n bytes after zeros up to a 4-byte boundary; returns their offset
  std::size_t append(const unsigned char* bytes, std::size_t n);
  // the accessor, to the model or (deferring) as a line of JSON; its index
  int push_accessor(tinygltf::Accessor&& a);
  // refuses to add to the model once deferring
  void check_not_deferring() const;

  tinygltf::Model& model_;
  detail::ScratchFile* sink_ = nullptr;
  std::vector<unsigned char> data_;
  bool deferring_ = false;
  Deferred deferred_;
  std::optional<NonFinite> nonfinite_;
};

}  // namespace dtx
