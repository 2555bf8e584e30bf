#pragma once
// The part on the table: a closed triangle mesh placed in machine coordinates
// (DESIGN.md section 4.1: `--object MESH [--scale S] [--place X,Y,Z]`). Loaded
// from OFF/PLY/STL/OBJ or built from a primitive, repaired when it is a
// polygon soup, refused when it does not bound a volume. Answers the queries
// probe physics needs: swept-ball first contact, distance, inside.
//
// Immutable once built; const queries are safe from several threads.

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/probe_physics.hpp"

namespace spdlog {
class logger;
}

namespace lamina::sim {

struct PartOptions {
  double scale = 1.0;              ///< applied first, about the mesh's own origin
  std::optional<Vec3> place;       ///< then the bounding-box bottom centre goes here, mm; none: keep coordinates
  bool allow_open = false;         ///< accept a mesh that does not bound a volume (--allow-open)
  std::shared_ptr<spdlog::logger> logger;  ///< repairs and refusals are logged here when set
};

/// What loading did to the input, for the log and the user.
struct PartReport {
  std::string source;                  ///< file path or primitive spec
  std::size_t input_points = 0, input_polygons = 0;
  std::size_t vertices = 0, triangles = 0;  ///< of the final mesh
  bool repaired = false;               ///< the soup needed repair (any of the counts below, or reorientation)
  std::size_t merged_points = 0;       ///< duplicate points merged
  std::size_t removed_polygons = 0;    ///< degenerate or duplicate polygons removed
  bool reoriented = false;             ///< polygons were flipped to a consistent, outward orientation
  bool closed = true;                  ///< the mesh bounds a volume
  std::vector<std::string> notes;      ///< one sentence per repair step taken
};

/// Box in machine coordinates, mm.
struct Box3 {
  Vec3 min, max;
};

/// Thrown when a part cannot be built: unreadable file, not a mesh, not closed.
struct PartError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Part {
public:
  /// `object` as `--object` takes it: a mesh file or a primitive ("sphere:25").
  static std::shared_ptr<const Part> load(const std::string& object, const PartOptions& options = {});
  /// From an in-memory polygon soup (a primitive, a test mesh): the same repair,
  /// closedness check, scaling and placement as a file.
  static std::shared_ptr<const Part> from_mesh(const TriangleMesh& soup, const PartOptions& options = {},
                                               std::string source = "mesh");

  ~Part();
  Part(const Part&) = delete;
  Part& operator=(const Part&) = delete;

  const TriangleMesh& mesh() const noexcept;
  const PartReport& report() const noexcept;
  Box3 bounding_box() const noexcept;
  bool closed() const noexcept;

  /// Strictly inside the material (CGAL Side_of_triangle_mesh); false on the
  /// surface and for an open part.
  bool inside(Vec3 p) const;
  /// Unsigned distance to the surface (CGAL AABB tree), mm.
  double distance(Vec3 p) const;
  /// The point of the surface closest to p (CGAL AABB tree).
  Vec3 closest_point(Vec3 p) const;
  /// True when the segment crosses or touches the surface (the stylus shaft check).
  bool intersects_segment(Vec3 a, Vec3 b) const;
  /// True when the triangle crosses or touches the surface (a swept shaft).
  bool intersects_triangle(Vec3 a, Vec3 b, Vec3 c) const;

  /// The fast swept-ball queries of probe physics.
  const ProbeTree& probe_tree() const noexcept;

  struct Impl;

private:
  explicit Part(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lamina::sim
