#include "buffer_builder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <cstdint>
#include <limits>
#include <stdexcept>

#include <nlohmann/json.hpp>


namespace dtx {

int component_size(int component_type) {
  return std::max(0, tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(component_type)));
}

int component_count(int type) { return std::max(0, tinygltf::GetNumComponentsInType(type)); }

int gltf_component_type(ComponentType c) {
  switch (c) {
    case ComponentType::Int8: return TINYGLTF_COMPONENT_TYPE_BYTE;
    case ComponentType::UInt8: return TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
    case ComponentType::Int16: return TINYGLTF_COMPONENT_TYPE_SHORT;
    case ComponentType::UInt16: return TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
    case ComponentType::UInt32: return TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    case ComponentType::Float: break;
  }
  return TINYGLTF_COMPONENT_TYPE_FLOAT;
}

namespace {
std::size_t pad4(std::size_t n) { return (n + 3) & ~std::size_t(3); }

// An accessor's description; its buffer view and bounds are set by the caller.
tinygltf::Accessor new_accessor(int component_type, int type, std::size_t count, bool normalized) {
  tinygltf::Accessor a;
  a.componentType = component_type;
  a.type = type;
  a.count = count;
  a.normalized = normalized;
  a.byteOffset = 0;
  a.bufferView = -1;
  a.sparse.isSparse = false;
  return a;
}

// JSON a sparse accessor costs beyond a dense one (its sparse object and one
// more buffer view), so tiny accessors stay dense where that is smaller overall
constexpr std::size_t kSparseJsonBytes = 160;

int index_type_for(std::size_t max_index) {
  if (max_index <= 0xFF) return TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
  if (max_index <= 0xFFFF) return TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  return TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
}

void put_index(std::vector<unsigned char>& out, std::size_t i, int type) {
  unsigned char b[4];
  int n = component_size(type);
  if (n == 1) b[0] = uint8_t(i);
  else if (n == 2) { uint16_t v = uint16_t(i); std::memcpy(b, &v, 2); }
  else { uint32_t v = uint32_t(i); std::memcpy(b, &v, 4); }
  out.insert(out.end(), b, b + n);
}
}  // namespace

std::size_t BufferBuilder::append(const unsigned char* bytes, std::size_t n) {
  if (!sink_) {
    data_.resize(pad4(data_.size()), 0);
    data_.insert(data_.end(), bytes, bytes + n);
    return data_.size() - n;
  }
  static constexpr unsigned char zeros[4] = {0, 0, 0, 0};
  sink_->append(zeros, pad4(sink_->size()) - sink_->size());
  const std::size_t at = sink_->size();
  sink_->append(bytes, n);
  return at;
}

void BufferBuilder::check_not_deferring() const {
  if (deferring_) throw std::logic_error("BufferBuilder: the model's accessors were added to after defer()");
}

int BufferBuilder::add_view(const unsigned char* bytes, std::size_t n, int target, std::size_t stride) {
  const std::size_t offset = append(bytes, n);
  if (deferring_) {
    // the keys tinygltf writes for a buffer view (same defaults left out)
    nlohmann::json v;
    v["buffer"] = 0;
    v["byteLength"] = n;
    if (offset > 0) v["byteOffset"] = offset;
    if (stride >= 4) v["byteStride"] = stride;
    if (target == TINYGLTF_TARGET_ARRAY_BUFFER || target == TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER) v["target"] = target;
    deferred_.views += v.dump();
    deferred_.views += '\n';
    return int(model_.bufferViews.size() + deferred_.view_count++);
  }
  tinygltf::BufferView bv;
  bv.buffer = 0;
  bv.byteOffset = offset;
  bv.byteLength = n;
  bv.byteStride = stride;
  bv.target = target;
  model_.bufferViews.push_back(bv);
  return int(model_.bufferViews.size()) - 1;
}

int BufferBuilder::push_accessor(tinygltf::Accessor&& a) {
  if (!deferring_) {
    model_.accessors.push_back(std::move(a));
    return int(model_.accessors.size()) - 1;
  }
  // the keys tinygltf writes for an accessor (sorted, as the rest of the
  // document is dumped): bounds of integer accessors as integers
  const char* type = a.type == TINYGLTF_TYPE_SCALAR ? "SCALAR"
                     : a.type == TINYGLTF_TYPE_VEC2 ? "VEC2"
                     : a.type == TINYGLTF_TYPE_VEC3 ? "VEC3"
                     : a.type == TINYGLTF_TYPE_VEC4 ? "VEC4"
                                                    : nullptr;
  if (!type) throw std::logic_error("BufferBuilder: a deferred accessor of a matrix type");
  nlohmann::json j;
  if (a.bufferView >= 0) j["bufferView"] = a.bufferView;
  if (a.byteOffset != 0) j["byteOffset"] = a.byteOffset;
  j["componentType"] = a.componentType;
  j["count"] = a.count;
  const bool real = a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT;
  for (auto [key, values] : {std::pair<const char*, const std::vector<double>*>{"min", &a.minValues},
                             {"max", &a.maxValues}}) {
    if (values->empty()) continue;
    nlohmann::json arr = nlohmann::json::array();
    for (double x : *values) real ? arr.push_back(x) : arr.push_back(static_cast<int>(x));
    j[key] = std::move(arr);
  }
  if (a.normalized) j["normalized"] = true;
  j["type"] = type;
  if (a.sparse.isSparse)
    j["sparse"] = {{"count", a.sparse.count},
                   {"indices", {{"bufferView", a.sparse.indices.bufferView},
                                {"byteOffset", a.sparse.indices.byteOffset},
                                {"componentType", a.sparse.indices.componentType}}},
                   {"values", {{"bufferView", a.sparse.values.bufferView}, {"byteOffset", a.sparse.values.byteOffset}}}};
  deferred_.accessors += j.dump();
  deferred_.accessors += '\n';
  return int(model_.accessors.size() + deferred_.accessor_count++);
}

int BufferBuilder::add_accessor(const std::vector<unsigned char>& packed, std::size_t count, int component_type,
                                int type, bool normalized, int target) {
  check_not_deferring();
  const std::size_t element = std::size_t(component_size(component_type)) * component_count(type);
  tinygltf::Accessor a = new_accessor(component_type, type, count, normalized);
  if (target == TINYGLTF_TARGET_ARRAY_BUFFER && element % 4 != 0) {
    const std::size_t stride = pad4(element);
    std::vector<unsigned char> strided(count * stride, 0);
    for (std::size_t i = 0; i < count; ++i)
      std::memcpy(strided.data() + i * stride, packed.data() + i * element, element);
    a.bufferView = add_view(strided.data(), strided.size(), target, stride);
  } else {
    a.bufferView = add_view(packed.data(), packed.size(), target);
  }
  model_.accessors.push_back(a);
  return int(model_.accessors.size()) - 1;
}

int BufferBuilder::add_floats(const Eigen::MatrixXd& rows, int type, int target, bool min_max) {
  const Eigen::MatrixXf f = rows.cast<float>();
  std::vector<unsigned char> packed(std::size_t(f.size()) * 4);
  for (Eigen::Index i = 0; i < f.rows(); ++i)
    for (Eigen::Index c = 0; c < f.cols(); ++c)
      std::memcpy(packed.data() + (i * f.cols() + c) * 4, &f(i, c), 4);
  int idx = add_accessor(packed, std::size_t(f.rows()), TINYGLTF_COMPONENT_TYPE_FLOAT, type, false, target);
  if (min_max) {
    tinygltf::Accessor& a = model_.accessors[idx];
    a.minValues.assign(f.cols(), 0.0);
    a.maxValues.assign(f.cols(), 0.0);
    for (Eigen::Index c = 0; c < f.cols(); ++c) {
      a.minValues[c] = f.rows() ? double(f.col(c).minCoeff()) : 0.0;
      a.maxValues[c] = f.rows() ? double(f.col(c).maxCoeff()) : 0.0;
    }
  }
  return idx;
}

namespace {
// A decoded value as stored in an integer component type.
template <class T>
T to_integer(double x, bool normalized) {
  constexpr double lo = double(std::numeric_limits<T>::min()), hi = double(std::numeric_limits<T>::max());
  // glTF 2.0 §3.11: signed normalized values use max(c / max, -1); min() is never needed
  const double q = std::round(normalized ? x * hi : x);
  return T(std::clamp(q, normalized && lo < 0 ? -hi : lo, hi));
}

template <class T>
double store(double x, bool normalized, unsigned char* p) {
  const T v = to_integer<T>(x, normalized);
  std::memcpy(p, &v, sizeof v);
  return double(v);
}
}  // namespace

int BufferBuilder::add_values(const Eigen::MatrixXd& rows, int type, const AttributeFormat& format, int target,
                              bool min_max) {
  if (format.component == ComponentType::Float) return add_floats(rows, type, target, min_max);
  const int ct = gltf_component_type(format.component), cs = component_size(ct);
  const std::size_t n = std::size_t(rows.rows()), nc = std::size_t(rows.cols());
  std::vector<unsigned char> packed(n * nc * std::size_t(cs));
  Eigen::MatrixXd stored(rows.rows(), rows.cols());
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t c = 0; c < nc; ++c) {
      const double x = rows(Eigen::Index(i), Eigen::Index(c));
      unsigned char* p = packed.data() + (i * nc + c) * std::size_t(cs);
      double& v = stored(Eigen::Index(i), Eigen::Index(c));
      switch (format.component) {
        case ComponentType::Int8: v = store<std::int8_t>(x, format.normalized, p); break;
        case ComponentType::UInt8: v = store<std::uint8_t>(x, format.normalized, p); break;
        case ComponentType::Int16: v = store<std::int16_t>(x, format.normalized, p); break;
        case ComponentType::UInt16: v = store<std::uint16_t>(x, format.normalized, p); break;
        default: v = store<std::uint32_t>(x, format.normalized, p); break;
      }
    }
  const int idx = add_accessor(packed, n, ct, type, format.normalized, target);
  if (min_max && n) {
    tinygltf::Accessor& a = model_.accessors[std::size_t(idx)];
    a.minValues.resize(nc);
    a.maxValues.resize(nc);
    for (std::size_t c = 0; c < nc; ++c) {
      a.minValues[c] = stored.col(Eigen::Index(c)).minCoeff();  // min/max of integer accessors: the stored values
      a.maxValues[c] = stored.col(Eigen::Index(c)).maxCoeff();
    }
  }
  return idx;
}

int BufferBuilder::add_indices(const std::vector<std::uint32_t>& indices) {
  std::uint32_t top = 0;
  for (std::uint32_t i : indices) top = std::max(top, i);
  const bool wide = top >= 0xFFFFu;  // the type's largest value is the primitive restart value
  const int ct = wide ? TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT : TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  std::vector<unsigned char> bytes(indices.size() * (wide ? 4 : 2));
  for (std::size_t i = 0; i < indices.size(); ++i) {
    if (wide) {
      std::memcpy(bytes.data() + 4 * i, &indices[i], 4);
    } else {
      const std::uint16_t v = std::uint16_t(indices[i]);
      std::memcpy(bytes.data() + 2 * i, &v, 2);
    }
  }
  return add_accessor(bytes, indices.size(), ct, TINYGLTF_TYPE_SCALAR, false, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
}

DeltaResult BufferBuilder::add_delta(const Eigen::MatrixX3d& delta, const DeltaFormat& format) {
  const int ct = format.component_type;
  const int cs = component_size(ct);
  const bool normalized = ct != TINYGLTF_COMPONENT_TYPE_FLOAT;
  const double qmax = ct == TINYGLTF_COMPONENT_TYPE_SHORT ? 32767.0 : 127.0;
  const std::size_t n = std::size_t(delta.rows()), element = std::size_t(cs) * 3;

  // stored element bytes, the stored values (for min/max) and non-zero rows
  std::vector<unsigned char> packed(n * element);
  Eigen::MatrixX3d stored(delta.rows(), 3);
  std::vector<std::size_t> nonzero;
  std::optional<NonFinite> bad;
  for (std::size_t i = 0; i < n; ++i) {
    bool nz = false;
    for (int c = 0; c < 3; ++c) {
      unsigned char* p = packed.data() + i * element + c * cs;
      if (!normalized) {
        float v = float(delta(Eigen::Index(i), c));
        if (!bad && !std::isfinite(v)) bad = NonFinite{-1, i, double(v)};
        std::memcpy(p, &v, 4);
        stored(Eigen::Index(i), c) = v;
        nz |= v != 0.0f;
      } else {
        double q = std::round(std::clamp(delta(Eigen::Index(i), c), -1.0, 1.0) * qmax);
        if (cs == 2) { int16_t v = int16_t(q); std::memcpy(p, &v, 2); }
        else { int8_t v = int8_t(q); std::memcpy(p, &v, 1); }
        stored(Eigen::Index(i), c) = q;  // min/max of normalized accessors are the stored integers
        nz |= q != 0.0;
      }
    }
    if (nz) nonzero.push_back(i);
  }

  tinygltf::Accessor a = new_accessor(ct, TINYGLTF_TYPE_VEC3, n, normalized);
  if (format.min_max) {
    a.minValues.assign(3, 0.0);
    a.maxValues.assign(3, 0.0);
    if (n) {
      for (int c = 0; c < 3; ++c) {
        a.minValues[c] = stored.col(c).minCoeff();
        a.maxValues[c] = stored.col(c).maxCoeff();
      }
    }
  }

  const bool deferred = deferring_;
  DeltaResult r = finish(a, packed.data(), element, nonzero, format.allow_sparse, TINYGLTF_TARGET_ARRAY_BUFFER);
  if (bad && deferred && !nonfinite_) {
    bad->accessor = r.accessor;
    nonfinite_ = bad;
  }
  return r;
}

DeltaResult BufferBuilder::add_scalars(const std::vector<float>& values, bool allow_sparse) {
  std::vector<std::size_t> nonzero;
  for (std::size_t i = 0; i < values.size(); ++i)
    if (values[i] != 0.0f) nonzero.push_back(i);
  tinygltf::Accessor a = new_accessor(TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, values.size(), false);
  return finish(a, reinterpret_cast<const unsigned char*>(values.data()), 4, nonzero, allow_sparse, 0);
}

void BufferBuilder::make_sparse(tinygltf::Accessor& a, std::size_t count, const std::vector<unsigned char>& idx,
                                int itype, const std::vector<unsigned char>& val) {
  a.sparse.isSparse = true;
  a.sparse.count = int(count);
  a.sparse.indices.bufferView = add_view(idx.data(), idx.size());
  a.sparse.indices.byteOffset = 0;
  a.sparse.indices.componentType = itype;
  a.sparse.values.bufferView = add_view(val.data(), val.size());
  a.sparse.values.byteOffset = 0;
}

DeltaResult BufferBuilder::add_scalars(std::size_t count, const std::vector<std::pair<std::size_t, float>>& nonzero,
                                       bool allow_sparse) {
  std::vector<std::pair<std::size_t, float>> nz;
  for (const auto& e : nonzero)
    if (e.second != 0.0f) nz.push_back(e);
  if (nz.empty() || scalars_bytes(count, nz.size(), allow_sparse) >= count * 4) {  // dense, as add_scalars writes it
    std::vector<float> dense(count, 0.0f);
    for (const auto& [i, v] : nz) dense.at(i) = v;
    return add_scalars(dense, allow_sparse);
  }
  // sparse, the same bytes as add_scalars (finish) writes for these values
  const int itype = index_type_for(count ? count - 1 : 0);
  std::vector<unsigned char> idx, val;
  for (const auto& [i, v] : nz) {
    put_index(idx, i, itype);
    const auto* p = reinterpret_cast<const unsigned char*>(&v);
    val.insert(val.end(), p, p + sizeof v);
  }
  tinygltf::Accessor a = new_accessor(TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, count, false);
  make_sparse(a, nz.size(), idx, itype, val);
  DeltaResult result;
  result.sparse = true;
  result.accessor = push_accessor(std::move(a));
  return result;
}

std::size_t BufferBuilder::scalars_bytes(std::size_t count, std::size_t nonzero, bool allow_sparse) {
  if (nonzero == 0) return 0;
  const std::size_t dense_bytes = count * 4;
  const int itype = index_type_for(count ? count - 1 : 0);
  const std::size_t sparse_bytes = pad4(nonzero * std::size_t(component_size(itype))) + pad4(nonzero * 4);
  return allow_sparse && sparse_bytes + kSparseJsonBytes < dense_bytes ? sparse_bytes + kSparseJsonBytes : dense_bytes;
}

DeltaResult BufferBuilder::finish(tinygltf::Accessor a, const unsigned char* packed, std::size_t element,
                                  const std::vector<std::size_t>& nonzero, bool allow_sparse, int target) {
  const std::size_t n = a.count;
  const std::size_t dense_bytes = n * pad4(element);
  const int itype = index_type_for(n ? n - 1 : 0);
  const std::size_t sparse_bytes =
      pad4(nonzero.size() * std::size_t(component_size(itype))) + pad4(nonzero.size() * element);
  DeltaResult result;
  if (nonzero.empty()) {
    result.zero = true;  // an accessor without buffer view reads as zeros
  } else if (allow_sparse && sparse_bytes + kSparseJsonBytes < dense_bytes) {
    std::vector<unsigned char> idx, val;
    for (std::size_t i : nonzero) {
      put_index(idx, i, itype);
      val.insert(val.end(), packed + i * element, packed + (i + 1) * element);
    }
    make_sparse(a, nonzero.size(), idx, itype, val);
    result.sparse = true;
  } else {
    const std::size_t stride = pad4(element);
    if (stride == element) {
      a.bufferView = add_view(packed, n * element, target);
    } else {
      std::vector<unsigned char> strided(n * stride, 0);
      for (std::size_t i = 0; i < n; ++i) std::memcpy(strided.data() + i * stride, packed + i * element, element);
      a.bufferView = add_view(strided.data(), strided.size(), target, stride);
    }
  }
  result.accessor = push_accessor(std::move(a));
  return result;
}

}  // namespace dtx
