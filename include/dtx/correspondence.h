#pragma once
//! \file correspondence.h
//! A triangle correspondence: many-to-many (source triangle, target triangle)
//! pairs, indices into the welded solver meshes' triangle lists.

#include <vector>

namespace dtx {

struct TrianglePair {
  int source = -1;
  int target = -1;
  bool operator==(const TrianglePair&) const = default;
};

using Correspondence = std::vector<TrianglePair>;

}  // namespace dtx
