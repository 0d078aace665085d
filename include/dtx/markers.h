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

//! Parses marker text. JSON when the first non-blank character is '{',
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

//! Resolves pins (the paper's vertex constraints, `--pin`, same file
//! formats): any count; several target vertices may follow one source vertex.
//! \throw CorrespondenceError naming the file: index out of range, or a
//!        target vertex pinned to two different source vertices
std::vector<Marker> resolve_pins(const MarkerFile& pins, const WeldedMesh& source, const WeldedMesh& target);

//! Content hash of resolved markers (order-independent).
std::string hash_markers(const std::vector<Marker>& markers);

}  // namespace dtx
