#pragma once
// The containment forest of one level (the data structure of the seed
// paper): a root is an outer wall, its children are holes (inner walls),
// their children islands (outer walls again), to any depth. Depth parity is
// recorded explicitly: even depth bounds material from outside, odd from
// inside.

#include <cstddef>
#include <vector>

#include "reconstruct/contour.hpp"

namespace lamina::reconstruct {

enum class WallKind { kOuter, kHole };

struct ForestNode {
  std::size_t contour = 0;            ///< index into the level's contours
  int parent = -1;                    ///< node index of the smallest enclosing contour, -1 for roots
  std::vector<std::size_t> children;  ///< node indices directly inside
  int depth = 0;                      ///< 0 for roots
  WallKind kind = WallKind::kOuter;   ///< kOuter when depth is even
  double area = 0;                    ///< enclosed area of the polygon alone, mm^2 (> 0)
};

/// Node i describes contour i. build_forest also orients every contour so
/// that material lies on its left: outer walls counter-clockwise, holes
/// clockwise (seen from +z).
struct Forest {
  std::vector<ForestNode> nodes;
  std::vector<std::size_t> roots;
};

/// Builds the forest of a level's contours (simple and mutually
/// non-crossing, as clean_level guarantees) and orients them.
Forest build_forest(std::vector<Contour>& contours);

/// Material area of a level: sum over outer walls minus holes, mm^2.
double material_area(const Forest& forest) noexcept;

}  // namespace lamina::reconstruct
