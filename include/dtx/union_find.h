#pragma once
//! \file union_find.h
//! Disjoint sets over 0..n-1 with path halving; the representative of a set
//! is its smallest member. Header-only part of core, shared by prepare (weld
//! components) and transfer; namespace detail: a helper, not a stable API.

#include <algorithm>
#include <numeric>
#include <vector>

namespace dtx::detail {

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(static_cast<std::size_t>(n)) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(int a, int b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

}  // namespace dtx::detail
