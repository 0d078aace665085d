#pragma once
//! \file correspond.h
//! Correspond stage (Sumner & Popovic 2004, section 5): deform the source
//! reference toward the target reference with markers as hard constraints,
//! then pair triangles whose centroids are close and whose normals agree.
//! See docs/correspondence.md.

#include <cmath>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "dtx/correspondence.h"
#include "dtx/diagnostics.h"
#include "dtx/markers.h"
#include "dtx/mesh.h"

namespace dtx {

struct CorrespondOptions {
  //! Weights of eq. 14 (E = w_S E_S + w_I E_I + w_C E_C). Lengths are measured
  //! with the target's bounding-box diagonal as unit, so the weights mean the
  //! same for meshes in any unit.
  double w_smooth = 1.0;
  double w_identity = 0.001;
  //! Phase 2: one solve per entry, closest valid points updated before each.
  //! Default: geometric, 1 to 5000 in four steps (ratio 5000^(1/3) = 17.1).
  std::vector<double> w_closest = {1.0, std::cbrt(5000.0), std::cbrt(5000.0 * 5000.0), 5000.0};
  //! Compatible-triangle centroid distance threshold, as a multiple of the
  //! target's mean edge length.
  double threshold = 1.0;
  int threads = 2;  //!< threads for the nearest-point queries
};

//! One solve of the fit: phase 1 (w_closest = 0) or a phase-2 step.
struct FitStep {
  double w_closest = 0;
  int constrained_vertices = 0;  //!< free vertices with a closest valid point
  double closest_seconds = 0;    //!< closest valid point queries
  double solve_seconds = 0;      //!< factorization + 3 back-substitutions
};

struct CorrespondReport {
  int markers = 0;
  double prealign_scale = 1;        //!< similarity scale applied to the source
  double prealign_seconds = 0;
  double setup_seconds = 0;         //!< adjacency, deformation-gradient rows, A^T A, symbolic analysis
  std::vector<FitStep> steps;       //!< phase 1 then each phase-2 step
  double distance_seconds = 0;      //!< fitted-surface distance evaluation
  double compatible_seconds = 0;
  double total_seconds = 0;
  //! Fitted source vertices' distance to the target surface, relative to the
  //! target's bounding-box diagonal.
  double mean_distance = 0;
  double max_distance = 0;
  long pairs = 0;
  int source_unmatched = 0;  //!< source triangles with no compatible target triangle within threshold
  int target_fallback = 0;   //!< target triangles matched to their nearest compatible source triangle
  //! Fitted source triangles facing away (normal dot < 0) from the closest
  //! target triangle to their centroid.
  int flipped_triangles = 0;
  double threshold = 0;       //!< absolute compatible-triangle threshold used
  bool from_cache = false;
  double cache_seconds = 0;   //!< reading (and verifying) the cache file
};

struct CorrespondResult {
  Correspondence pairs;  //!< sorted by (source, target), no duplicates
  Points fitted;         //!< #V_source by 3: the fitted source, in the target's frame
  CorrespondReport report;
};

//! The similarity x -> scale * rotation * x + translation (Umeyama) taking
//! the markers' source positions to their target positions: the fit's
//! pre-alignment, and the rotation the transfer stage decides its
//! orientation from (TransferOptions::measured_rotation).
struct MarkerSimilarity {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d linear = Eigen::Matrix3d::Identity();  //!< scale * rotation, as fitted
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};
//! \throw CorrespondenceError (markers out of range, fewer than 3, collinear or coincident)
MarkerSimilarity marker_similarity(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers);

//! Deforms `source` toward `target` (both welded solver meshes): similarity
//! pre-alignment (Umeyama) on the markers, then the two-phase minimization of
//! eq. 14 with the marker vertices held at their target positions.
//! With no markers at all (meshes that overlap, see measure_overlap): no
//! pre-alignment and no phase 1; phase 2 starts from the source as it is.
//! Returns #V_source by 3 fitted positions (unreferenced vertices: pre-aligned).
//! \throw CorrespondenceError (markers out of range, fewer than 3 or
//!        collinear), SolverError (factorization/solve failed)
Points fit_source(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers,
                  const CorrespondOptions& options, CorrespondReport* report = nullptr,
                  Diagnostics* diag = nullptr);

//! Compatible triangles between a fitted source and the target, both ways:
//! every pair whose centroids are within `threshold` (absolute) and whose
//! normals are less than 90 degrees apart; every target triangle without one
//! gets its nearest compatible source triangle. Sorted, deduplicated.
Correspondence compatible_triangles(const TriMesh& fitted_source, const TriMesh& target, double threshold,
                                    int threads = 2, CorrespondReport* report = nullptr);

//! Mean edge length of a mesh (0 if it has no triangles).
double mean_edge_length(const TriMesh& mesh);

//! Distances of one mesh's vertices (those on a triangle) to the other's
//! surface, as fractions of the target's bounding-box diagonal.
struct OverlapSide {
  double mean = 0, p90 = 0, max = 0;
};

//! How far two rest meshes occupy the same space (docs/correspondence.md,
//! "Without markers"): LOD chains, remeshes and re-exports do; different
//! characters, or one moved or rotated, do not.
struct Overlap {
  double bbox_iou = 0;        //!< axis-aligned bounding boxes: intersection / union volume
  double diagonal_ratio = 0;  //!< source bbox diagonal / target bbox diagonal
  OverlapSide source_to_target, target_to_source;
  double surface_distance = 0;  //!< the larger of the two mean distances
  bool overlaps = false;        //!< bbox_iou >= kOverlapMinIoU and surface_distance <= kOverlapMaxDistance
  double seconds = 0;
};

//! Limits of the overlap test, measured (docs/correspondence.md): decimated
//! and remeshed copies lie far inside, horse/camel and moved copies far outside.
inline constexpr double kOverlapMinIoU = 0.95;
inline constexpr double kOverlapMaxDistance = 0.0025;

//! Measures the overlap of two welded solver meshes (exact closest points on
//! each surface from the other's vertices). 	hrow CorrespondenceError (no
//! triangles, zero extent), InputError (non-finite positions)
Overlap measure_overlap(const TriMesh& source, const TriMesh& target, int threads = 2);

//! Distance of each row of `points` to the surface of `mesh` (exact closest
//! point), in the mesh's units: the marker editor colours the fitted source
//! by it. \throw CorrespondenceError when the mesh has no triangles
std::vector<double> surface_distances(const Points& points, const TriMesh& mesh, int threads = 2);

//! fit_source, then compatible_triangles with threshold = options.threshold
//! times the target's mean edge length; fills the report.
CorrespondResult correspond(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers,
                            const CorrespondOptions& options = {}, Diagnostics* diag = nullptr);

}  // namespace dtx
