#pragma once
// Retarget without markers where the rest meshes overlap (docs/markers.md,
// "No markers: meshes that overlap"): the pipeline's decision and its gates.

#include "pipeline_util.h"
#include "dtx/correspond.h"
#include "dtx/pipeline.h"

namespace dtx::detail {

//! True when the job's correspondence is the closest-point fit alone:
//! `--markers auto`, or no --markers / --correspondence and solver meshes of
//! different topologies.
bool markerless(const RetargetSettings& s, const Side& source, const Side& target);

//! Measures the overlap of the rest meshes and records it in the report
//! (counts overlap_*, choices.markers). \throw CorrespondenceError when they
//! do not overlap, saying what was measured and how to make markers
Overlap require_overlap(const RetargetSettings& s, const Side& source, const Side& target, RunReport& report);

//! The quality gate of a markerless fit: its mean distance must be within
//! --max-fit-distance, or kWarnFitDistance when none is given.
//! \throw QualityError saying how to make markers
void require_markerless_fit(const RetargetSettings& s, const CorrespondReport& fit);

}  // namespace dtx::detail
