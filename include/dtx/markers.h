#pragma once
//! \file markers.h
//! Marker points that pair a source vertex with a target vertex, as written
//! by hand (JSON, schemas/markers.schema.json) or in the `.cons` format of
//! earlier implementations, and their resolution against welded meshes.

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "dtx/prepare.h"

namespace dtx {

//! One end of a marker: a vertex index into the file's own (original,
//! unwelded) vertex order, or a position snapped to the nearest welded vertex.
struct MarkerPoint {
  int vertex = -1;                                      //!< original vertex index; -1: use position
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  //!< used when vertex < 0
};

struct MarkerSpec {
  std::string name;  //!< optional label, used in messages
  MarkerPoint source, target;
};

//! Markers as read from a file, before resolution.
struct MarkerFile {
  std::string path;  //!< file name used in messages
  std::vector<MarkerSpec> markers;
};

//! A resolved marker: welded vertex indices of the solver meshes.
struct Marker {
  int source = -1;
  int target = -1;
  bool operator==(const Marker&) const = default;
};

//! Parses marker text. JSON when the first non-blank character is '{'; the
//! YAML list of public implementations when `name` ends in .yaml/.yml or the
//! first non-comment line starts with `markers:` (a `markers:` block list of
//! quoted `"SRC:TGT"` strings, 0-based; nothing else of YAML is accepted);
//! otherwise `.cons` (first line N, then N lines `SRC, TGT`, 0-based).
//! \param name file name used in messages
//! \throw InputError (syntax, wrong types, count mismatch) naming `name`
MarkerFile parse_markers(std::string_view text, const std::string& name);

//! Reads and parses a markers file. \throw InputError naming the path
MarkerFile read_markers(const std::string& path);

//! Resolves markers against the welded source and target meshes: vertex
//! indices through WeldedMesh::to_welded, positions snapped to the nearest
//! welded vertex. Exact duplicate pairs are merged.
//! \throw CorrespondenceError naming the file: index out of range, one source
//!        vertex paired with two different targets, fewer than 3 markers, or
//!        markers collinear on either mesh (the similarity pre-alignment
//!        needs 3 non-collinear points)
std::vector<Marker> resolve_markers(const MarkerFile& markers, const WeldedMesh& source,
                                    const WeldedMesh& target);

//! Each marker's welded ends, in file order, nothing merged or refused but
//! an index out of range (the marker editor shows the check's flags instead
//! of refusing). \throw CorrespondenceError naming the file
std::vector<Marker> marker_vertices(const MarkerFile& markers, const WeldedMesh& source, const WeldedMesh& target);

//! A mirror plane: the points x with x[axis] = offset.
struct SymmetryPlane {
  int axis = 0;
  double offset = 0;
  //! Mean distance of the reflected vertices to their nearest vertex, over
  //! the bounding-box diagonal (0: exactly symmetric).
  double score = 0;
};

//! The plane through the bounding-box centre, perpendicular to the axis
//! (x, y or z) whose reflection maps the vertices closest onto the mesh's own
//! vertices (mean nearest-vertex distance over at most 4000 evenly strided
//! vertices): the plane the marker editor mirrors pairs across.
//! \throw CorrespondenceError when the mesh has no vertices
SymmetryPlane symmetry_plane(const TriMesh& mesh);

//! Resolves pins (the paper's vertex constraints, `--pin`, same file
//! formats): any count; several target vertices may follow one source vertex.
//! \throw CorrespondenceError naming the file: index out of range, or a
//!        target vertex pinned to two different source vertices
std::vector<Marker> resolve_pins(const MarkerFile& pins, const WeldedMesh& source, const WeldedMesh& target);

//! Content hash of resolved markers (order-independent).
std::string hash_markers(const std::vector<Marker>& markers);

//! The markers with every position end replaced by a vertex index in the
//! mesh's own (original, unwelded) vertex order: the first original vertex
//! of the nearest welded vertex, so resolving the result gives the same
//! solver vertices as resolving the input. Index ends and names are kept.
//! \param snapped when given, the largest distance a position moved, as a
//!        fraction of that mesh's bounding-box diagonal
//! \throw CorrespondenceError naming the file and marker: an index out of range
MarkerFile markers_to_indices(const MarkerFile& markers, const WeldedMesh& source, const WeldedMesh& target,
                              double* snapped = nullptr);

//! Markers as `.cons` text (count line, then `SRC, TGT` lines).
//! \throw UsageError naming `name` when a marker end is a position (`.cons`
//!        holds vertex indices only)
std::string format_cons(const MarkerFile& markers, const std::string& name);
//! Markers as dtx-markers JSON (schemas/markers.schema.json), names kept.
std::string format_markers_json(const MarkerFile& markers);

// ---- dtx markers auto: markers from rigs (docs/markers.md) ----

//! A skinned mesh as the rig pairing sees it.
struct Rig {
  std::vector<std::string> joints;            //!< joint names (may be empty: such joints are never paired)
  std::vector<Eigen::Vector3d> positions;     //!< rest world position of each joint
  //! #V_welded by #joints: skin weight of each joint at each welded solver vertex.
  Eigen::MatrixXd weights;
};

//! The key names are compared by after the exact name: the part after the
//! last ':' or '|' (`mixamorig:`, `Armature|`), split at separators and
//! lower-to-upper case changes, lower-cased, without `mixamorig` / `bip01` /
//! `bip001` tokens, `left`/`l` and `right`/`r` as a `.l` / `.r` suffix:
//! "mixamorig:LeftUpLeg", "Bip01 L UpLeg" and "up_leg_L" all give "upleg.l".
std::string joint_key(const std::string& name);

//! Reads a joint map (schemas/joint-map.schema.json): source joint name ->
//! target joint name. 	hrow InputError naming the file
std::vector<std::pair<std::string, std::string>> read_joint_map(const std::string& path);

struct RigMarkers {
  MarkerFile markers;                     //!< position markers, one per placed joint pair, named after the joints
  std::vector<std::pair<std::string, std::string>> pairs;  //!< joint pairs placed (source, target)
  std::vector<std::string> unmatched_source, unmatched_target;  //!< joints with a name but no partner
  std::vector<std::string> skipped;       //!< pairs not placed, with the reason
};

//! Pairs the joints of two rigs (the joint map first, then exact names, then
//! joint_key; a name or key shared by several joints of one side is not
//! used), and for each pair places a marker on each mesh at the vertex
//! nearest to the joint's rest position among the vertices the joint
//! dominates (weight >= 0.5). Pairs where a joint dominates no vertex, or
//! whose vertex an earlier pair took, are skipped.
//! 	hrow CorrespondenceError when fewer than 3 pairs are placed, naming the
//!        unmatched joints
RigMarkers rig_markers(const Rig& source, const WeldedMesh& source_mesh, const Rig& target,
                       const WeldedMesh& target_mesh,
                       const std::vector<std::pair<std::string, std::string>>& joint_map = {});

// ---- dtx markers check (docs/markers.md) ----

struct MarkerCheckOptions {
  //! A marker is an outlier when its residual exceeds this multiple of the
  //! median residual (docs/markers.md: measured on horse -> camel).
  double outlier_factor = 4.5;
  //! Two markers are near-duplicates when their ends lie within this
  //! fraction of the bounding-box diagonal of each mesh, on both meshes.
  double near_fraction = 0.005;
};

struct MarkerCheckEntry {
  int index = 0;                    //!< position in the file
  std::string name;
  int source_vertex = -1, target_vertex = -1;  //!< welded solver vertices
  Eigen::Vector3d source_position = Eigen::Vector3d::Zero();  //!< world frame, welded vertex
  Eigen::Vector3d target_position = Eigen::Vector3d::Zero();
  //! |similarity(source) - target| over the target's bounding-box diagonal.
  double residual = 0;
  bool outlier = false;
  int duplicate_of = -1;       //!< earlier marker with the same source and target vertex
  int conflict_with = -1;      //!< earlier marker pairing the same source vertex with another target
  int shares_target_with = -1; //!< earlier marker with another source vertex on the same target vertex
  int near_duplicate_of = -1;  //!< earlier marker within near_fraction on both meshes
  bool flagged() const {
    return outlier || duplicate_of >= 0 || conflict_with >= 0 || shares_target_with >= 0 || near_duplicate_of >= 0;
  }
};

struct MarkerCheck {
  std::vector<MarkerCheckEntry> entries;  //!< one per marker of the file, in order
  int distinct = 0;                       //!< markers after merging exact duplicates
  double scale = 1;                       //!< similarity scale
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double median_residual = 0, max_residual = 0, rms_residual = 0;
  double outlier_limit = 0;               //!< outlier_factor * median_residual
  double source_diagonal = 0, target_diagonal = 0;
  int outliers = 0, duplicates = 0, conflicts = 0, shared_targets = 0, near_duplicates = 0;
  int flagged() const;  //!< markers with any flag
  //! The markers the fit uses (first of each source vertex), as resolve_markers gives them.
  std::vector<Marker> fit_markers;
};

//! Resolves every marker (never merging or refusing conflicts: they are
//! flagged), fits the similarity pre-alignment to the distinct ones and
//! measures each marker's residual.
//! \throw CorrespondenceError naming the file: an index out of range, fewer
//!        than 3 distinct markers, or markers that determine no similarity
MarkerCheck check_markers(const MarkerFile& markers, const WeldedMesh& source, const WeldedMesh& target,
                          const MarkerCheckOptions& options = {});

}  // namespace dtx
