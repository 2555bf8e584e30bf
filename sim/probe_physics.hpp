#pragma once
// Probe physics: where a stylus ball of radius r, swept along a segment, first
// touches a triangle mesh. Plain value types, no CGAL: this is the hot path of
// every emulated touch, so it keeps its own flat AABB tree (bounding-volume
// hierarchy) of the triangles, visited nearest-first and pruned by the best
// contact found so far. The contact is computed in closed form per triangle
// (face, edge and vertex cases of a sphere swept against a triangle), so it is
// exact to rounding, far below 1 um at machine scale.

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "drivers/device.hpp"

namespace lamina::sim {

using drivers::Vec3;

/// An indexed triangle mesh (a part's surface), mm. Triangles are oriented
/// counter-clockwise seen from outside when the mesh bounds a volume.
struct TriangleMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

/// First contact of a swept ball with the mesh.
struct SweepContact {
  double t = 0;          ///< fraction of the segment travelled at contact, in [0, 1]
  Vec3 centre;           ///< ball centre at contact
  Vec3 surface_point;    ///< the point of the mesh the ball touches
  std::uint32_t triangle = 0;  ///< index of a touched triangle
};

class ProbeTree {
public:
  ProbeTree() = default;
  explicit ProbeTree(const TriangleMesh& mesh);

  std::size_t triangle_count() const noexcept { return triangles_.size(); }

  /// First contact of a ball of `radius` whose centre moves from `from` to
  /// `to`. A feature the ball already touches at `from` counts only if the
  /// motion goes deeper into it (then t == 0); one the ball leaves is ignored,
  /// so a ball resting on the surface may move away from it.
  std::optional<SweepContact> first_contact(Vec3 from, Vec3 to, double radius) const;

  /// True when some triangle lies strictly closer than `radius` to `p`.
  bool overlaps(Vec3 p, double radius) const;

  /// Unsigned distance from `p` to the mesh (infinity for an empty mesh).
  double distance(Vec3 p) const;

private:
  /// Per-triangle data precomputed for the sweep.
  struct Triangle {
    Vec3 a, b, c;
    Vec3 normal;  ///< unit normal ((b-a) x (c-a) normalised); zero for a degenerate triangle
  };
  /// A node of the tree; a leaf when count > 0 (triangles first..first+count
  /// of order_), else an inner node whose children are `first` and `first+1`.
  struct Node {
    double lo[3], hi[3];
    std::uint32_t first = 0;
    std::uint32_t count = 0;
  };

  std::uint32_t build(std::uint32_t begin, std::uint32_t end, const std::vector<Vec3>& centroids);

  std::vector<Triangle> triangles_;
  std::vector<std::uint32_t> order_;
  std::vector<Node> nodes_;
};

/// Closest point of triangle (a, b, c) to p (Ericson, Real-Time Collision Detection 5.1.5).
Vec3 closest_point_on_triangle(Vec3 p, Vec3 a, Vec3 b, Vec3 c) noexcept;

}  // namespace lamina::sim
