#pragma once
// Does a tube tiling fold through material? The minimum-area tiling of two
// contours of very different shape (a slot of the lower level that the
// upper level closes over, an overhang that ends between the levels) can
// join a point deep in the slot to a point across solid material: the skin
// then cuts through the part, far from its surface, though it is still a
// closed manifold.
//
// The test is local, on each rung (an edge from a lower point p to an upper
// point q of the tiling). Where p lies inside the upper contour's region the
// surface grows outward from p going up, so the rung must leave the lower
// region; where p lies outside it, the rung must enter the lower region. The
// same holds at q for the lower contour. A rung that goes the wrong way by
// more than `tolerance_mm` and by more than half its own length folds.
//
// Cost: O(m + n) for the containment of every point (strips of the other
// contour's edges) plus O(triangles).

#include <cstddef>
#include <cstdint>
#include <vector>

#include "reconstruct/geometry.hpp"
#include "reconstruct/slab_mesh.hpp"

namespace lamina::reconstruct {

struct TubeFold {
  std::size_t rungs = 0;      ///< rungs that fold
  double worst_mm = 0;        ///< how far the worst one runs the wrong way
  Point2 where;               ///< its lower end
};

/// Checks the tube triangles `mesh.triangles[first_triangle..]`, built by
/// tile_tube from `lower` (vertices k_lower_vertex | lower_base + i) and
/// `upper` (k_upper_vertex | upper_base + j), both with material on their left.
TubeFold find_tube_folds(const std::vector<Point2>& lower, std::uint32_t lower_base, const std::vector<Point2>& upper,
                         std::uint32_t upper_base, const SlabMesh& mesh, std::size_t first_triangle,
                         double tolerance_mm);

/// Even-odd containment of each point in `polygon` (points on the boundary
/// go either way), through horizontal strips of its edges: O(points + edges)
/// for a contour whose edges are short against its height.
std::vector<bool> points_in_polygon(const std::vector<Point2>& points, const std::vector<Point2>& polygon);

}  // namespace lamina::reconstruct
