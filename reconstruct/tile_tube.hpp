#pragma once
// Tube tiling: the band of triangles joining one contour of a level to its
// partner on the next level (a 1:1 transition), by dynamic programming over
// the two contours (minimum total triangle area, the classic optimal tiling
// of Fuchs, Kedem and Uselton) restricted to a band around the arc-length
// correspondence. The start is chosen by shape: the upper point closest to
// the lower contour's first point once the centroids are aligned, so a tube
// that shifts sideways is still tiled without twisting.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "reconstruct/geometry.hpp"
#include "reconstruct/slab_mesh.hpp"

namespace lamina::reconstruct {

struct TubeOptions {
  std::size_t band = 16;  ///< half width of the DP band, points (grows with contour size)
  /// Tile as if the upper contour were moved onto the lower one's centroid:
  /// for two sections far apart sideways (paired by shape, or joined). The
  /// real tube is that tiling sheared by the move, an affine map that keeps
  /// it free of self-intersections if it was, where the least-area tiling
  /// of the two as placed crowds its rungs on their facing sides and folds.
  bool align_centroids = false;
};

/// Appends to `out` the triangles of the tube between `lower` (at z_lower)
/// and `upper` (at z_upper), both oriented with material on their left.
/// Their vertices are referred to as k_lower_vertex | (lower_base + i) and
/// k_upper_vertex | (upper_base + j). Returns the total area, mm^2.
double tile_tube(const std::vector<Point2>& lower, double z_lower, std::uint32_t lower_base,
                 const std::vector<Point2>& upper, double z_upper, std::uint32_t upper_base,
                 SlabMesh& out, const TubeOptions& options = {});

}  // namespace lamina::reconstruct
