#pragma once
//! \file transfer.h
//! Transfer stage: deformation transfer (Sumner & Popović 2004, sections 3-4).
//! The target's linear system is built and factored once per (target,
//! correspondence); each source frame then costs one O(n) right-hand side and
//! a back-substitution. See docs/transfer.md for the equations and the code.

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "dtx/correspondence.h"
#include "dtx/diagnostics.h"
#include "dtx/mesh.h"

namespace dtx {

//! The paper's vertex constraint: target vertex \p target follows source
//! vertex \p source (target rest position + mapped source displacement).
struct VertexPin {
  int source = -1;
  int target = -1;
  bool operator==(const VertexPin&) const = default;
};

//! How the engine turns source gradients into the target's frame.
enum class Orientation {
  Auto,      //!< decided from the measured rotation (choose_orientation)
  Identity,  //!< no rotation: eq. 5 as written
  Fitted,    //!< the measured rotation, whatever it is
  Snapped,   //!< (result only) the nearest of the 24 axis-aligned rotations
};
//! "auto", "identity", "fitted", "snapped".
const char* orientation_name(Orientation o) noexcept;
//! Parses "auto" | "identity" | "fitted". \throw UsageError otherwise
Orientation parse_orientation(const std::string& name);

//! Auto thresholds, from measurements (docs/transfer.md): a rotation within
//! kIdentityDegrees of the identity is taken as the identity (different
//! shapes standing in the same frame measure up to ~10 degrees), one within
//! kSnapDegrees of an axis-aligned rotation (Z-up vs Y-up, facing -Z vs +Z)
//! is snapped to it, anything else is used as measured.
inline constexpr double kIdentityDegrees = 15.0;
inline constexpr double kSnapDegrees = 15.0;

struct OrientationChoice {
  Orientation used = Orientation::Identity;  //!< Identity, Snapped or Fitted
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  //!< the rotation applied to gradients
  double measured_degrees = 0;  //!< angle of the measured rotation from the identity
  double snap_degrees = 0;      //!< its angle from the nearest axis-aligned rotation
  double used_degrees = 0;      //!< angle of the rotation applied
};

//! Angle of a rotation matrix from the identity, in degrees.
double rotation_degrees(const Eigen::Matrix3d& R);
//! The axis-aligned rotation (a signed permutation with determinant 1, one of
//! 24) nearest to \p R.
Eigen::Matrix3d nearest_axis_rotation(const Eigen::Matrix3d& R);
//! The gradient rotation for \p requested given the measured source->target
//! rotation \p measured (need not be exactly orthonormal; its closest
//! rotation is used). Auto: Identity when the measured angle is below
//! identity_degrees; Snapped when it lies within snap_degrees of an
//! axis-aligned rotation; Fitted otherwise.
OrientationChoice choose_orientation(const Eigen::Matrix3d& measured, Orientation requested,
                                     double identity_degrees = kIdentityDegrees,
                                     double snap_degrees = kSnapDegrees);

struct TransferOptions {
  //! Target vertices that follow source vertices exactly. They are eliminated
  //! from the unknowns, so the factorization is still done once.
  std::vector<VertexPin> pins;
  //! Triangles whose shape quality 4*sqrt(3)*area / (sum of squared edge
  //! lengths) (1 for equilateral, 0 for zero area) is below this are
  //! degenerate: dropped from the energy and counted in TransferStats.
  double degenerate_quality = 1e-6;
  //! Frames per back-substitution (each frame is 3 right-hand-side columns),
  //! lowered where the right-hand-side block would exceed max_block_bytes.
  int block_frames = 32;
  std::size_t max_block_bytes = std::size_t(256) << 20;
  //! Threads for right-hand-side assembly (parallel over frames); 0 = all
  //! hardware threads. OpenBLAS is never running while these do.
  int threads = 0;
  //! OpenBLAS threads during the factorization; 0 leaves OpenBLAS's setting.
  int blas_threads = 0;
  //! OpenBLAS threads during back-substitutions (restored afterwards); 0
  //! leaves OpenBLAS's setting. The supernodal solves are made of small BLAS
  //! calls, where OpenBLAS threads spin and compete with the assembly
  //! threads: 1 was 1.3-2.5x faster than 2 on the 2-core machine.
  int solve_blas_threads = 1;
  //! Linear map taking source displacements to target displacements (used
  //! for anchoring translations and pins). Unset: scale * the gradient
  //! rotation chosen below, the scale of the Umeyama similarity fitted to
  //! paired rest triangle centroids.
  std::optional<Eigen::Matrix3d> displacement_map;
  //! How source gradients are turned into the target's frame (S' = R S R^T):
  //! Auto decides from measured_rotation (see choose_orientation), Identity is
  //! eq. 5 as written (gradients in world axes), Fitted uses measured_rotation as it is.
  Orientation orientation = Orientation::Auto;
  //! Source -> target rotation measured from the markers (the correspond
  //! stage's pre-alignment, marker_similarity()). Unset: the rotation of the
  //! similarity fitted to paired rest triangle centroids.
  std::optional<Eigen::Matrix3d> measured_rotation;
  //! Auto thresholds (degrees); see choose_orientation and docs/transfer.md.
  double identity_degrees = kIdentityDegrees;
  double snap_degrees = kSnapDegrees;
};

struct TransferStats {
  int source_vertices = 0;
  int source_triangles = 0;
  int target_vertices = 0;
  int target_triangles = 0;
  long pairs = 0;                       //!< correspondence pairs given
  long pairs_used = 0;                  //!< pairs left after dropping degenerate triangles
  int degenerate_source_triangles = 0;  //!< among triangles referenced by a pair
  int degenerate_target_triangles = 0;
  int unmatched_target_triangles = 0;   //!< non-degenerate target triangles without any pair
  int energy_components = 0;            //!< connected pieces of the triangles in the energy
  int anchored_components = 0;          //!< pieces without a pin, translated by their centroid
  int pinned_components = 0;            //!< pieces holding at least one pin
  int rigid_components = 0;             //!< target components without any matched triangle
  int loose_vertices = 0;               //!< vertices in no energy triangle (follow a translation)
  int pins = 0;
  int unknowns = 0;                     //!< rows of the factored matrix
  long matrix_nonzeros = 0;
  long factor_nonzeros = 0;
  double build_seconds = 0;             //!< gradients, matrix assembly, components
  double factor_seconds = 0;            //!< CHOLMOD analyze + factorize
  // Accumulated over all solve() calls:
  long frames_solved = 0;
  double rhs_seconds = 0;               //!< right-hand-side assembly (parallel over frames)
  double backsub_seconds = 0;           //!< CHOLMOD back-substitutions
  double finish_seconds = 0;            //!< anchoring, pins, output positions
  Eigen::Matrix3d displacement_map = Eigen::Matrix3d::Identity();  //!< scale*rotation used
  OrientationChoice orientation;  //!< gradient rotation chosen, and the angles it was chosen from
};

//! Pairs (i, i) for every triangle when \p source and \p target have the same
//! vertex count and the same index triples (self-transfer, no markers).
//! \throw CorrespondenceError naming the first difference otherwise.
Correspondence identity_correspondence(const TriMesh& source, const TriMesh& target);

//! Deformation transfer from a source mesh to a target mesh.
//!
//! The constructor precomputes the source rest frames' inverses (eq. 3-4),
//! assembles the target's normal matrix with the fourth vertices eliminated
//! (eq. 5/9, reduced exactly), fixes one vertex per unpinned connected piece
//! and factors it once with CHOLMOD supernodal Cholesky.
//!
//! `solve` is safe to call from several threads (calls are serialized).
class DeformationTransfer {
 public:
  //! \param source_rest  welded source mesh in its rest pose
  //! \param target_rest  welded target mesh in its rest pose
  //! \param correspondence (source triangle, target triangle) pairs, many-to-many
  //! \param diag  receives warnings (degenerate, unmatched, rigid parts); may be null
  //! \throw CorrespondenceError (indices out of range, nothing usable),
  //!        InputError (non-finite or out-of-range mesh data), SolverError
  DeformationTransfer(const TriMesh& source_rest, const TriMesh& target_rest,
                      const Correspondence& correspondence, const TransferOptions& options = {},
                      Diagnostics* diag = nullptr);
  ~DeformationTransfer();
  DeformationTransfer(DeformationTransfer&&) noexcept;
  DeformationTransfer& operator=(DeformationTransfer&&) noexcept;
  DeformationTransfer(const DeformationTransfer&) = delete;
  DeformationTransfer& operator=(const DeformationTransfer&) = delete;

  //! Target vertex positions (#V_target by 3) for each source frame
  //! (#V_source by 3, same vertex order as source_rest).
  //! \param diag  progress ("transfer", frames done, total) and interrupt checks; may be null
  //! \throw InputError (wrong row count, non-finite positions), SolverError, InterruptedError
  std::vector<Points> solve(const std::vector<Points>& source_frames, Diagnostics* diag = nullptr) const;
  //! Same, into \p out (resized to the frame count); entries that already
  //! are #V_target by 3 are overwritten in place, so a caller streaming
  //! blocks of frames avoids reallocating (and first-touching) its outputs.
  void solve(const std::vector<Points>& source_frames, std::vector<Points>& out, Diagnostics* diag = nullptr) const;
  //! One frame.
  Points solve(const Points& source_frame) const;

  //! Frames per back-substitution (TransferOptions::block_frames, lowered by
  //! max_block_bytes). A frame's result can differ in the last bits with the
  //! frames solved beside it: a caller streaming a clip in calls of a multiple
  //! of this many frames gets the same results as from one call.
  int block_frames() const;
  //! Counts and timings; the solve timings are updated by solve(), so read
  //! them when no solve() is running on another thread.
  const TransferStats& stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dtx
