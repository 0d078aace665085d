#include "gltf_draco.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <map>

#include <draco/compression/decode.h>
#include <draco/mesh/mesh.h>

#include "dtx/error.h"
#include "gltf_accessor.h"

namespace dtx {

namespace {

template <class T>
bool convert_point(const draco::PointAttribute& att, draco::PointIndex p, int n, unsigned char* out) {
  T tmp[16];
  if (!att.ConvertValue<T>(att.mapped_index(p), std::int8_t(n), tmp)) return false;
  std::memcpy(out, tmp, sizeof(T) * std::size_t(n));
  return true;
}

bool convert(const draco::PointAttribute& att, draco::PointIndex p, int n, int component_type, unsigned char* out) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: return convert_point<std::int8_t>(att, p, n, out);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return convert_point<std::uint8_t>(att, p, n, out);
    case TINYGLTF_COMPONENT_TYPE_SHORT: return convert_point<std::int16_t>(att, p, n, out);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return convert_point<std::uint16_t>(att, p, n, out);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return convert_point<std::uint32_t>(att, p, n, out);
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return convert_point<float>(att, p, n, out);
  }
  return false;
}

// Appends bytes to a buffer (4-byte aligned) and returns a new buffer view.
int append_view(tinygltf::Model& model, int buffer, const std::vector<unsigned char>& bytes, int target) {
  std::vector<unsigned char>& data = model.buffers[std::size_t(buffer)].data;
  while (data.size() % 4) data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = buffer;
  view.byteOffset = data.size();
  view.byteLength = bytes.size();
  view.target = target;
  data.insert(data.end(), bytes.begin(), bytes.end());
  model.bufferViews.push_back(view);
  return int(model.bufferViews.size() - 1);
}

}  // namespace

void decompress_draco(tinygltf::Model& model, const std::vector<DracoPrimitive>& draco, const std::string& file,
                      Diagnostics& diag, const ReadOptions& options) {
  if (draco.empty()) return;
  // How many primitives use each accessor: a shared one is cloned, not rewritten.
  std::map<int, int> uses;
  for (const tinygltf::Mesh& m : model.meshes)
    for (const tinygltf::Primitive& p : m.primitives) {
      for (const auto& [name, a] : p.attributes) ++uses[a];
      if (p.indices >= 0) ++uses[p.indices];
      for (const auto& t : p.targets)
        for (const auto& [name, a] : t) ++uses[a];
    }
  auto own_accessor = [&](int& index) {
    if (uses[index] > 1) {
      --uses[index];
      model.accessors.push_back(model.accessors[std::size_t(index)]);
      index = int(model.accessors.size() - 1);
      uses[index] = 1;
    }
    return &model.accessors[std::size_t(index)];
  };

  for (const DracoPrimitive& dp : draco) {
    tinygltf::Mesh& mesh = model.meshes[std::size_t(dp.mesh)];
    tinygltf::Primitive& prim = mesh.primitives[std::size_t(dp.primitive)];
    const std::string what = "mesh " + std::to_string(dp.mesh) + (mesh.name.empty() ? "" : " '" + mesh.name + "'") +
                             " primitive " + std::to_string(dp.primitive) + " (Draco)";
    auto fail = [&](const std::string& problem) -> void { throw InputError(file + ": " + what + ": " + problem); };

    const tinygltf::BufferView& bv = model.bufferViews[std::size_t(dp.buffer_view)];
    if (bv.buffer < 0 || std::size_t(bv.buffer) >= model.buffers.size()) fail("buffer view has no buffer");
    const int buffer = bv.buffer;
    if (bv.byteOffset + bv.byteLength > model.buffers[std::size_t(buffer)].data.size())
      fail("compressed data exceeds its buffer");
    draco::DecoderBuffer in;
    in.Init(reinterpret_cast<const char*>(model.buffers[std::size_t(buffer)].data.data() + bv.byteOffset),
            bv.byteLength);
    draco::Decoder decoder;
    auto decoded = decoder.DecodeMeshFromBuffer(&in);
    if (!decoded.ok()) fail("Draco decoding failed: " + decoded.status().error_msg_string());
    std::unique_ptr<draco::Mesh> dm = std::move(decoded).value();
    if (!dm) fail("Draco decoding produced no mesh");
    const std::size_t np = dm->num_points(), nf = dm->num_faces();
    if (np > options.max_elements || nf * 3 > options.max_elements)
      fail(std::to_string(np) + " points / " + std::to_string(nf) + " faces exceed the limit of " +
           std::to_string(options.max_elements) + " elements");

    // Attributes, by the extension's Draco unique ids.
    for (auto& [name, accessor_index] : prim.attributes) {
      auto id = dp.attributes.find(name);
      if (id == dp.attributes.end()) {
        // Not compressed: a plain accessor, which must describe the decoded points.
        const tinygltf::Accessor& a = model.accessors.at(std::size_t(accessor_index));
        if (a.bufferView < 0 && !a.sparse.isSparse) fail("attribute " + name + " is neither compressed nor stored");
        if (a.count != np)
          fail("uncompressed attribute " + name + " has " + std::to_string(a.count) + " elements, Draco decoded " +
               std::to_string(np) + " points");
        continue;
      }
      if (accessor_index < 0 || std::size_t(accessor_index) >= model.accessors.size())
        fail("attribute " + name + " accessor " + std::to_string(accessor_index) + " does not exist");
      const draco::PointAttribute* att = dm->GetAttributeByUniqueId(std::uint32_t(id->second));
      if (!att) fail("attribute " + name + ": Draco id " + std::to_string(id->second) + " is not in the compressed data");
      tinygltf::Accessor& a = *own_accessor(accessor_index);
      const int n = gltf_type_components(a.type), cs = gltf_component_size(a.componentType);
      if (n == 0 || n > 4 || cs == 0) fail("attribute " + name + " has an unusable accessor type");
      if (att->num_components() != n)
        fail("attribute " + name + " has " + std::to_string(int(att->num_components())) +
             " components in the Draco data, its accessor says " + gltf_type_name(a.type));
      if (a.count != np)
        diag.warn(file + ": " + what + ": attribute " + name + " accessor count " + std::to_string(a.count) +
                  " differs from the " + std::to_string(np) + " decoded points; using the decoded data");
      std::vector<unsigned char> bytes(np * std::size_t(n * cs));
      for (std::size_t p = 0; p < np; ++p)
        if (!convert(*att, draco::PointIndex(std::uint32_t(p)), n, a.componentType, bytes.data() + p * std::size_t(n * cs)))
          fail("attribute " + name + ": Draco values cannot be converted to the accessor's component type");
      a.bufferView = append_view(model, buffer, bytes, TINYGLTF_TARGET_ARRAY_BUFFER);
      a.byteOffset = 0;
      a.count = np;
      a.sparse.isSparse = false;
      a.sparse.count = 0;
      if (!a.minValues.empty() || name == "POSITION") {
        // Min/max of the decoded values (POSITION requires them).
        AccessorReader reader(model, file, options);
        const AccessorData d = reader.read(accessor_index, what + " " + name);
        a.minValues.assign(std::size_t(n), std::numeric_limits<double>::infinity());
        a.maxValues.assign(std::size_t(n), -std::numeric_limits<double>::infinity());
        for (std::size_t r = 0; r < d.count; ++r)
          for (int c = 0; c < n; ++c) {
            a.minValues[std::size_t(c)] = std::min(a.minValues[std::size_t(c)], d(r, c));
            a.maxValues[std::size_t(c)] = std::max(a.maxValues[std::size_t(c)], d(r, c));
          }
        if (d.count == 0) a.minValues.clear(), a.maxValues.clear();
      }
    }

    // Indices: the smallest type that holds them, unless the declared one does.
    std::uint32_t max_index = 0;
    std::vector<std::uint32_t> idx(nf * 3);
    for (std::size_t f = 0; f < nf; ++f) {
      const draco::Mesh::Face& face = dm->face(draco::FaceIndex(std::uint32_t(f)));
      for (int k = 0; k < 3; ++k) {
        idx[3 * f + std::size_t(k)] = face[k].value();
        max_index = std::max(max_index, face[k].value());
      }
    }
    if (nf > 0 && max_index >= np)
      fail("decoded face index " + std::to_string(max_index) + " is out of range (" + std::to_string(np) + " points)");
    tinygltf::Accessor* ia;
    if (prim.indices >= 0) {
      ia = own_accessor(prim.indices);
      if (ia->count != idx.size())
        diag.warn(file + ": " + what + ": indices accessor count " + std::to_string(ia->count) + " differs from the " +
                  std::to_string(idx.size()) + " decoded indices; using the decoded data");
    } else {
      model.accessors.emplace_back();
      prim.indices = int(model.accessors.size() - 1);
      ia = &model.accessors.back();
      ia->type = TINYGLTF_TYPE_SCALAR;
      ia->componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    }
    int ct = ia->componentType;
    const std::uint32_t cap = ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE    ? 0xFFu
                              : ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ? 0xFFFFu
                              : ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT   ? 0xFFFFFFFFu
                                                                             : 0u;
    if (max_index >= cap)  // the maximum value is the primitive restart value
      ct = max_index < 0xFFFFu ? TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT : TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    const int cs = gltf_component_size(ct);
    std::vector<unsigned char> bytes(idx.size() * std::size_t(cs));
    for (std::size_t i = 0; i < idx.size(); ++i) {
      if (cs == 1) bytes[i] = std::uint8_t(idx[i]);
      else if (cs == 2) { const std::uint16_t v = std::uint16_t(idx[i]); std::memcpy(&bytes[2 * i], &v, 2); }
      else std::memcpy(&bytes[4 * i], &idx[i], 4);
    }
    ia->type = TINYGLTF_TYPE_SCALAR;
    ia->componentType = ct;
    ia->normalized = false;
    ia->count = idx.size();
    ia->byteOffset = 0;
    ia->sparse.isSparse = false;
    ia->minValues.clear();
    ia->maxValues.clear();
    ia->bufferView = append_view(model, buffer, bytes, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    model.buffers[std::size_t(buffer)].uri.clear();  // its data no longer matches any file
    prim.extensions.erase("KHR_draco_mesh_compression");
  }
  for (auto* list : {&model.extensionsUsed, &model.extensionsRequired})
    list->erase(std::remove(list->begin(), list->end(), std::string("KHR_draco_mesh_compression")), list->end());
}

}  // namespace dtx
