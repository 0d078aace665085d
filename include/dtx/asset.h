#pragma once
//! \file asset.h
//! What the read stage produces: a scene graph with decoded primitives,
//! skins and animations, in plain std/Eigen types. Static formats
//! (OBJ/PLY/OFF/STL) become one node holding one mesh with one primitive.

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dtx {

//! Opaque handle to the parsed source document (the glTF model), kept only so
//! the writer can carry materials, textures, images, cameras, extensions and
//! extras through unchanged. Geometry, skins, node transforms and animations
//! are read from the Asset's decoded data, never from the document.
struct GltfDocument;

enum class Interpolation { Linear, Step, CubicSpline };
enum class AnimPath { Translation, Rotation, Scale, Weights };

struct MorphTarget {
  std::string name;
  Eigen::MatrixX3d position;  //!< #V by 3 displacement, or empty
  Eigen::MatrixX3d normal;    //!< #V by 3 displacement, or empty
  Eigen::MatrixX3d tangent;   //!< #V by 3 displacement (xyz), or empty
};

//! How a glTF vertex attribute stores each component.
enum class ComponentType { Int8, UInt8, Int16, UInt16, UInt32, Float };

//! How an attribute was stored in the file, so a writer can store its decoded
//! values the same way (normalized integers decode to [0,1] / [-1,1]).
struct AttributeFormat {
  ComponentType component = ComponentType::Float;
  bool normalized = false;
};

//! A decoded vertex attribute other than POSITION, NORMAL, TANGENT, JOINTS_n
//! and WEIGHTS_n (those have their own fields): TEXCOORD_n, COLOR_n, custom
//! `_NAME` attributes.
struct VertexAttribute {
  std::string name;        //!< "TEXCOORD_0", "COLOR_0", "_CUSTOM", ...
  //! #V by 1..4 (SCALAR..VEC4), or by 4/9/16 (MAT2/3/4, column-major) when
  //! matrix is set; normalized integers decoded, sparse data applied.
  Eigen::MatrixXd values;
  AttributeFormat format;  //!< as stored
  bool matrix = false;
};

//! One glTF primitive, decoded (sparse, normalized, quantized and Draco data
//! resolved), in the mesh's local space.
struct Primitive {
  Eigen::MatrixX3d position;   //!< #V by 3
  Eigen::MatrixX3d normal;     //!< #V by 3 or empty
  Eigen::MatrixX4d tangent;    //!< #V by 4 or empty
  //! #F by 3; strips and fans converted to triangles (their zero-area
  //! stitching triangles dropped); empty for points/lines primitives, which
  //! are kept (so indices match the document) but skipped with a warning.
  Eigen::MatrixX3i triangles;
  Eigen::MatrixXi joints;      //!< #V by 4k (all JOINTS_n sets side by side) or empty
  //! #V by 4k, same shape as joints, rows sum to 1: the reader renormalizes
  //! (one warning per primitive with the number of vertices that were off);
  //! all-zero rows are bound to their first joint.
  Eigen::MatrixXd weights;
  std::vector<MorphTarget> targets;
  std::vector<std::string> attributes;  //!< attribute names, sorted ("JOINTS_0", "POSITION", "TEXCOORD_0", ...)
  //! Every attribute not held above (TEXCOORD_n, COLOR_n, custom), decoded
  //! once, in name order.
  std::vector<VertexAttribute> other_attributes;
  //! How each attribute named in `attributes` was stored (POSITION, NORMAL,
  //! TANGENT, JOINTS_n, WEIGHTS_n and the others); Float when absent (static
  //! formats).
  std::map<std::string, AttributeFormat> formats;
  //! Points and lines primitives (mode 0..3): their indices as stored, empty
  //! when the primitive is not indexed. Triangle modes use `triangles`.
  std::vector<std::uint32_t> indices;
  int material = -1;
  int mode = 4;        //!< glTF primitive mode as stored (4 = triangles)
  bool draco = false;  //!< decoded from KHR_draco_mesh_compression
};

struct Mesh {
  std::string name;
  std::vector<Primitive> primitives;
  std::vector<double> weights;            //!< default morph weights (mesh.weights), may be empty
  std::vector<std::string> target_names;  //!< mesh.extras.targetNames when present
};

struct Node {
  std::string name;
  int parent = -1;
  std::vector<int> children;
  int mesh = -1;
  int skin = -1;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  std::optional<Eigen::Matrix4d> matrix;  //!< set when the node uses `matrix` instead of TRS
  std::vector<double> weights;            //!< node.weights override, may be empty
};

struct Skin {
  std::string name;
  std::vector<int> joints;                           //!< node indices
  std::vector<Eigen::Matrix4d> inverse_bind_matrices;  //!< one per joint (identity when absent)
  int skeleton = -1;
};

struct Channel {
  int node = -1;
  AnimPath path = AnimPath::Translation;
  Interpolation interpolation = Interpolation::Linear;
  std::vector<double> input;  //!< key times, seconds, strictly increasing
  //! One row per key (three per key for CUBICSPLINE: in-tangent, value,
  //! out-tangent); columns: 3 (T, S), 4 (rotation x,y,z,w) or #targets.
  Eigen::MatrixXd output;
};

struct Animation {
  std::string name;
  std::vector<Channel> channels;
  double start() const;  //!< smallest key time (0 if none)
  double end() const;    //!< largest key time (0 if none)
};

struct Asset {
  std::string path;    //!< file it was read from
  std::string format;  //!< "gltf", "glb", "obj", "ply", "off", "stl", "fbx", "dae"
  std::vector<Node> nodes;
  std::vector<int> roots;  //!< root nodes of the default scene
  std::vector<Mesh> meshes;
  std::vector<Skin> skins;
  std::vector<Animation> animations;
  std::vector<std::string> extensions_used;  //!< extensionsUsed as stored in the file (Draco included)
  std::shared_ptr<const GltfDocument> document;  //!< null for static formats
  //! Length of one file unit in metres as the file declares it (FBX
  //! GlobalSettings UnitScaleFactor / 100, COLLADA <unit meter>); 0 when the
  //! format has no such declaration (glTF is metres by definition; OBJ/PLY/
  //! OFF/STL declare nothing). Positions in the Asset are already in metres.
  double declared_unit_metres = 0;
  //! Up and front axes as the file declares them ("+Y", "-Z", ...; FBX
  //! GlobalSettings UpAxis/FrontAxis with their signs, COLLADA <up_axis>);
  //! empty when undeclared. The Asset itself is already glTF's +Y up, +Z front.
  std::string declared_up_axis;
  std::string declared_front_axis;
};

}  // namespace dtx
