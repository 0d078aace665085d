#include "gltf_draco.h"

#include <algorithm>
#include <cstring>

#include <draco/compression/decode.h>
#include <draco/mesh/mesh.h>

#include "dtx/error.h"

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

}  // namespace

DracoData decode_draco(const tinygltf::Model& model, const DracoPrimitive& dp, const std::string& file,
                       Diagnostics& diag, const ReadOptions& options) {
  const tinygltf::Mesh& mesh = model.meshes.at(std::size_t(dp.mesh));
  const tinygltf::Primitive& prim = mesh.primitives.at(std::size_t(dp.primitive));
  const std::string what = "mesh " + std::to_string(dp.mesh) + (mesh.name.empty() ? "" : " '" + mesh.name + "'") +
                           " primitive " + std::to_string(dp.primitive) + " (Draco)";
  auto fail = [&](const std::string& problem) -> void { throw InputError(file + ": " + what + ": " + problem); };

  const tinygltf::BufferView& bv = model.bufferViews[std::size_t(dp.buffer_view)];
  if (bv.buffer < 0 || std::size_t(bv.buffer) >= model.buffers.size()) fail("buffer view has no buffer");
  const auto& buffer = model.buffers[std::size_t(bv.buffer)].data;
  if (bv.byteOffset + bv.byteLength > buffer.size()) fail("compressed data exceeds its buffer");
  draco::DecoderBuffer in;
  in.Init(reinterpret_cast<const char*>(buffer.data() + bv.byteOffset), bv.byteLength);
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&in);
  if (!decoded.ok()) fail("Draco decoding failed: " + decoded.status().error_msg_string());
  std::unique_ptr<draco::Mesh> dm = std::move(decoded).value();
  if (!dm) fail("Draco decoding produced no mesh");
  const std::size_t np = dm->num_points(), nf = dm->num_faces();
  if (np > options.max_elements || nf * 3 > options.max_elements)
    fail(std::to_string(np) + " points / " + std::to_string(nf) + " faces exceed the limit of " +
         std::to_string(options.max_elements) + " elements");

  DracoData out;
  out.points = np;
  // Attributes, by the extension's Draco unique ids.
  for (const auto& [name, accessor_index] : prim.attributes) {
    if (accessor_index < 0 || std::size_t(accessor_index) >= model.accessors.size())
      fail("attribute " + name + " accessor " + std::to_string(accessor_index) + " does not exist");
    const tinygltf::Accessor& a = model.accessors[std::size_t(accessor_index)];
    auto id = dp.attributes.find(name);
    if (id == dp.attributes.end()) {
      // Not compressed: a plain accessor, which must describe the decoded points.
      if (a.bufferView < 0 && !a.sparse.isSparse) fail("attribute " + name + " is neither compressed nor stored");
      if (a.count != np)
        fail("uncompressed attribute " + name + " has " + std::to_string(a.count) + " elements, Draco decoded " +
             std::to_string(np) + " points");
      continue;
    }
    const draco::PointAttribute* att = dm->GetAttributeByUniqueId(std::uint32_t(id->second));
    if (!att) fail("attribute " + name + ": Draco id " + std::to_string(id->second) + " is not in the compressed data");
    const int n = gltf_type_components(a.type), cs = gltf_component_size(a.componentType);
    if (n == 0 || n > 4 || cs == 0) fail("attribute " + name + " has an unusable accessor type");
    if (att->num_components() != n)
      fail("attribute " + name + " has " + std::to_string(int(att->num_components())) +
           " components in the Draco data, its accessor says " + gltf_type_name(a.type));
    if (a.count != np)
      diag.warn(file + ": " + what + ": attribute " + name + " accessor count " + std::to_string(a.count) +
                " differs from the " + std::to_string(np) + " decoded points; using the decoded data");
    // Converted to the accessor's component type, then decoded as the accessor
    // says (normalized or not), exactly as a stored accessor would be.
    AccessorData d;
    d.count = np;
    d.components = n;
    d.values.resize(np * std::size_t(n));
    unsigned char element[16 * 4];
    for (std::size_t p = 0; p < np; ++p) {
      if (!convert(*att, draco::PointIndex(std::uint32_t(p)), n, a.componentType, element))
        fail("attribute " + name + ": Draco values cannot be converted to the accessor's component type");
      for (int c = 0; c < n; ++c)
        d.values[p * std::size_t(n) + std::size_t(c)] =
            gltf_component_value(element + std::size_t(c * cs), a.componentType, a.normalized);
    }
    out.attributes.emplace(name, std::move(d));
  }

  out.indices.resize(nf * 3);
  std::uint32_t max_index = 0;
  for (std::size_t f = 0; f < nf; ++f) {
    const draco::Mesh::Face& face = dm->face(draco::FaceIndex(std::uint32_t(f)));
    for (int k = 0; k < 3; ++k) {
      out.indices[3 * f + std::size_t(k)] = face[k].value();
      max_index = std::max(max_index, face[k].value());
    }
  }
  if (nf > 0 && max_index >= np)
    fail("decoded face index " + std::to_string(max_index) + " is out of range (" + std::to_string(np) + " points)");
  if (prim.indices >= 0 && std::size_t(prim.indices) < model.accessors.size() &&
      model.accessors[std::size_t(prim.indices)].count != out.indices.size())
    diag.warn(file + ": " + what + ": indices accessor count " +
              std::to_string(model.accessors[std::size_t(prim.indices)].count) + " differs from the " +
              std::to_string(out.indices.size()) + " decoded indices; using the decoded data");
  return out;
}

}  // namespace dtx
