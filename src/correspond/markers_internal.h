#pragma once
// Internal to the correspond stage: marker point resolution shared by
// markers.cpp and markers_check.cpp.

#include <string>

#include "dtx/markers.h"

namespace dtx::detail {

//! Welded vertex of one marker end. \throw CorrespondenceError naming `where`
int resolve_marker_point(const MarkerPoint& p, const WeldedMesh& mesh, const std::string& where, const char* side);

}  // namespace dtx::detail
