#include "dtx/read.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "dtx/error.h"
#include "assimp_reader.h"
#include "gltf_reader.h"
#include "static_mesh.h"

namespace dtx {

namespace {

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  if (!ext.empty() && ext[0] == '.') ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

bool is_static_format(const std::string& ext) {
  return ext == "obj" || ext == "ply" || ext == "off" || ext == "stl";
}

}  // namespace

Asset read_asset(const std::string& path, Diagnostics& diag, const ReadOptions& options) {
  const std::string ext = lower_extension(path);
  if (ext == "gltf" || ext == "glb") return read_gltf(path, ext, diag, options);
  if (ext == "fbx" || ext == "dae") return read_assimp(path, ext, diag, options);
  if (!is_static_format(ext))
    throw UnsupportedError(path + ": unsupported file type '." + ext +
                           "' (expected .gltf, .glb, .fbx, .dae, .obj, .ply, .off or .stl)");
  TriMesh mesh = read_static_mesh(path, ext, diag, options);
  Asset asset;
  asset.path = path;
  asset.format = ext;
  Primitive prim;
  prim.position = std::move(mesh.V);
  prim.triangles = std::move(mesh.F);
  prim.attributes = {"POSITION"};
  Mesh m;
  m.name = std::filesystem::path(path).stem().string();
  m.primitives.push_back(std::move(prim));
  asset.meshes.push_back(std::move(m));
  Node node;
  node.name = asset.meshes[0].name;
  node.mesh = 0;
  asset.nodes.push_back(std::move(node));
  asset.roots = {0};
  return asset;
}

TriMesh read_mesh(const std::string& path, Diagnostics& diag, const ReadOptions& options) {
  const std::string ext = lower_extension(path);
  if (ext == "gltf" || ext == "glb" || ext == "fbx" || ext == "dae")
    throw UnsupportedError(path + ": read_mesh reads static meshes (OBJ/PLY/OFF/STL); use read_asset for glTF, FBX and COLLADA");
  if (!is_static_format(ext))
    throw UnsupportedError(path + ": unsupported file type '." + ext + "' (expected .obj, .ply, .off or .stl)");
  return read_static_mesh(path, ext, diag, options);
}

}  // namespace dtx
