#pragma once
// Internal: bounds-checked glTF accessor decoding (strides, all component
// types, normalized integers, matrix column padding, sparse substitution).

#include <cstdint>
#include <string>
#include <vector>

#include "dtx/read.h"
#include "tinygltf.h"

namespace dtx {

//! Decoded accessor: count rows of `components` values, row-major.
struct AccessorData {
  std::size_t count = 0;
  int components = 0;
  std::vector<double> values;
  double operator()(std::size_t row, int col) const { return values[row * std::size_t(components) + std::size_t(col)]; }
};

//! Number of components of a glTF accessor type (SCALAR 1 ... MAT4 16), 0 if unknown.
int gltf_type_components(int type);
//! Size in bytes of a glTF component type, 0 if unknown.
int gltf_component_size(int component_type);
//! Name of a glTF accessor type ("VEC3"), for messages.
std::string gltf_type_name(int type);
//! One component at p as a double; normalized integers mapped to [0,1] / [-1,1].
double gltf_component_value(const unsigned char* p, int component_type, bool normalized);

//! Reads accessors of one model, checking every byte range before it is
//! touched. Messages start with the file name and the caller's context.
class AccessorReader {
 public:
  AccessorReader(const tinygltf::Model& model, std::string file, const ReadOptions& options)
      : model_(model), file_(std::move(file)), options_(options) {}

  //! Values as doubles; normalized integers mapped to [0,1] / [-1,1] when the
  //! accessor says `normalized`. what: context for messages ("mesh 'Body' primitive 0 POSITION").
  AccessorData read(int accessor, const std::string& what) const;

  //! Like read, and requires the accessor's type to be one of `types`
  //! (TINYGLTF_TYPE_*) and its component type one of `component_types` (empty: any).
  AccessorData read_as(int accessor, const std::string& what, const std::vector<int>& types,
                       const std::vector<int>& component_types = {}) const;

  //! The type checks of read_as alone (for data decoded elsewhere, e.g. Draco).
  void check_type(int accessor, const std::string& what, const std::vector<int>& types,
                  const std::vector<int>& component_types = {}) const;

  //! Index list: SCALAR of unsigned byte/short/int, every value < vertex_count.
  std::vector<std::uint32_t> read_indices(int accessor, std::size_t vertex_count, const std::string& what) const;

  const tinygltf::Accessor& accessor(int index, const std::string& what) const;
  [[noreturn]] void fail(const std::string& what, const std::string& problem) const;

 private:
  //! A checked byte range of `count` elements in a buffer view.
  struct Span {
    const unsigned char* base = nullptr;
    std::size_t count = 0, stride = 0;
    int type = 0, component_type = 0;
  };
  //! Checks that `count` elements at byte_offset fit the buffer view (and the
  //! view its buffer), honouring byteStride when allowed; throws otherwise.
  Span locate(int buffer_view, std::size_t byte_offset, std::size_t count, int type, int component_type,
              bool allow_stride, const std::string& what, const std::string& label) const;
  //! Decodes a located span into out (row-major); matrix elements honour
  //! glTF's 4-byte column alignment.
  void decode(const Span& span, bool normalized, double* out) const;

  const tinygltf::Model& model_;
  std::string file_;
  const ReadOptions& options_;
};

}  // namespace dtx
