#pragma once
// The skin: the surface grown level by level from the contours (DESIGN.md
// section 1). The daemon feeds levels one at a time; the offline tool calls
// reconstruct() once.
//
//   Skin skin(options, logger);
//   if (auto s = skin.add_level(level); !s) handle(*s.error);   // bad input: skin unchanged
//   TriangleMesh partial = skin.mesh();   // open at the lowest and highest level
//   skin.insert_level(refined);           // one slab replaced by two
//   skin.finish();                        // caps the two ends: closed 2-manifold
//
// Errors are values (Status, Result): no call throws on bad input, and a
// failed call leaves the Skin exactly as it was.
//
// Coordinates: every level is rounded to float32 as it comes in, and every
// point the skin makes (mid-slab, crossings) lies on that grid too, so the
// mesh is exactly what a PLY or STL file stores and the checks made as the
// slabs are built hold for the file as written (check_skin, below). A level
// whose rounding would make its contours touch stays in double, with a
// warning; the writers then keep double precision (mesh_io.hpp).
//
// Cost: add_level and insert_level build only the one or two slabs next to
// the new level (triangles are stored per slab; filling a cavity, below,
// also marks the triangles of its shell in the few slabs it spans, and
// searches them once for it); mesh() assembles
// everything and is O(total size). mesh_snapshot() shares the stored pieces
// instead of copying them: O(levels) pointer copies, for a publisher that
// takes a revision after every level and assembles it only when asked.

#include <cstddef>
#include <memory>
#include <vector>

#include "reconstruct/contour_set.hpp"
#include "reconstruct/error.hpp"
#include "reconstruct/level.hpp"
#include "reconstruct/mesh.hpp"
#include "reconstruct/mesh_check.hpp"
#include "reconstruct/slab_mesh.hpp"
#include "reconstruct/transition.hpp"
#include "reconstruct/warning.hpp"

namespace spdlog {
class logger;
}

namespace lamina::reconstruct {

struct SkinOptions {
  LevelOptions level;
  std::size_t tube_band = 16;        ///< half width of the tiling DP band, in points
  double plateau_fraction = 0.6;     ///< shelf share of a group's area above which a near-coincident step is a plateau
  /// Sections of neighbouring levels that do not overlap are joined across
  /// the slab when at most this many level spacings apart (tan 75 degrees:
  /// a thin feature leaning up to 75 degrees) and the smaller is thin (see
  /// correspondence.hpp); farther, up to twice it, the slab gets a warning.
  /// 0: no joins.
  double join_reach_spacings = 3.7320508075688772;
  double join_width_spacings = 2.0;  ///< the widest the smaller section may be (least width), for a join
};

struct LevelReport {
  double z = 0;
  std::size_t source_line = 0;
  std::size_t contours = 0, points = 0;
  std::size_t outer_walls = 0, holes = 0;
  int max_depth = 0;                 ///< deepest forest node (2 = island in a hole)
  double material_area_mm2 = 0;
  ContourRepairs repairs;
  std::vector<Warning> warnings;
};

struct SlabReport {
  double lower_z = 0, upper_z = 0;
  std::vector<Transition> transitions;   ///< one per connected group of the correspondence
  bool ambiguous = false;                ///< some transition is n:m, or several critical points
  std::vector<Warning> warnings;
  std::size_t triangles = 0;
  /// Pairs of this slab's triangles that intersect (counted as the slab is
  /// built; 0 unless a warning says why not): with the seams between slabs
  /// (see check_skin) the self-intersections of the whole skin.
  std::size_t crossing_pairs = 0;
  /// Triangles with an edge between two points of one level that is not an
  /// edge of its contours, or with three corners on one level (never, by
  /// construction; counted so that check_skin can rely on the seams).
  std::size_t seam_faults = 0;
};

struct SkinReport {
  std::vector<LevelReport> levels;       ///< by increasing z
  std::vector<SlabReport> slabs;         ///< by increasing z
  bool finished = false;
  long implied_euler_characteristic = 0; ///< from end caps and transitions (meaningful when no slab is ambiguous)
  std::size_t ambiguous_slabs = 0;
};

/// One level's vertices as the skin's mesh numbers them: the points of its
/// cleaned, oriented contours, contour after contour.
struct LevelVertices {
  double z = 0;
  std::vector<Point2> points;
  std::vector<std::uint32_t> base;   ///< first index in points of each contour
};

/// The skin's mesh at one moment as shared, immutable pieces. The skin never
/// changes a piece it has handed out (a new level replaces the slab it
/// splits), so a snapshot stays valid while the skin grows.
struct SkinMeshSnapshot {
  struct Slab {
    std::size_t lower = 0, upper = 0;             ///< indices into levels
    std::shared_ptr<const SlabMesh> mesh;
    /// Triangles of mesh left out, increasing: the walls of filled cavities
    /// (see Skin). nullptr when none.
    std::shared_ptr<const std::vector<std::uint32_t>> dropped;
  };
  struct Cap {
    std::size_t level = 0;                        ///< index into levels
    std::vector<std::array<std::uint32_t, 3>> triangles;  ///< into that level's points, outward
  };
  std::vector<std::shared_ptr<const LevelVertices>> levels;  ///< by increasing z
  std::vector<Slab> slabs;                                   ///< by increasing z
  std::vector<Cap> caps;                                     ///< the two end caps once finished
  std::size_t vertex_count() const;  ///< before unused points are dropped: at least the mesh's
  std::size_t triangle_count() const;
};

/// The snapshot as one mesh: the same vertices and triangles, in the same
/// order, as Skin::mesh() gave when the snapshot was taken; no vertex that
/// no triangle uses (a filled cavity's points, for one, are dropped). O(total).
TriangleMesh assemble_mesh(const SkinMeshSnapshot& snapshot);

/// Cavities: a hole of one level (or a few) that no hole of the levels
/// around it continues is closed above and below: the skin would enclose a
/// void, a closed shell of its own facing inwards. A probe cannot measure a
/// void it cannot reach, so such a hole is open somewhere between the
/// levels (a tunnel finer than the spacing, or one running along them).
/// The skin fills it: the shell's triangles are left out of the mesh (a
/// closed component removed, the rest unchanged), and the slab that closed
/// it carries a kNonSimpleSlab warning with kInsertLevel at the hole's
/// level. Only shells of hole walls and shelves are filled, spanning at most
/// a few levels, with no other contour inside them.
class Skin {
 public:
  explicit Skin(SkinOptions options = {}, std::shared_ptr<spdlog::logger> logger = nullptr);
  ~Skin();
  Skin(Skin&&) noexcept;
  Skin& operator=(Skin&&) noexcept;
  Skin(const Skin&) = delete;
  Skin& operator=(const Skin&) = delete;

  /// Adds a level at any z not already in the skin (usually below the lowest
  /// or above the highest; a z between two levels behaves as insert_level).
  Status add_level(const RawLevel& level);
  /// Adds a level strictly between two existing levels: their slab is
  /// replaced by two (adaptive refinement). kNotBetweenLevels otherwise.
  Status insert_level(const RawLevel& level);
  /// Caps the lowest and highest levels: mesh() is then closed. Levels may
  /// still be added or inserted afterwards; the caps follow the ends.
  Status finish();
  bool finished() const noexcept;

  std::size_t level_count() const noexcept;
  std::vector<double> level_z() const;          ///< increasing
  /// The skin as one mesh: open at both end levels until finish(). O(total).
  TriangleMesh mesh() const;
  /// The pieces mesh() assembles, shared: O(levels), plus the two caps'
  /// triangulation once finished.
  SkinMeshSnapshot mesh_snapshot() const;
  SkinReport report() const;
  /// report().implied_euler_characteristic without copying the report. O(slabs).
  long implied_euler_characteristic() const;
  /// Report of the slab whose lower level is `lower_z`, nullptr if none. O(log n).
  const SlabReport* slab_report(double lower_z) const;
  const LevelReport* level_report(double z) const;
  /// The cleaned, oriented level at `z` with its forest, nullptr if none. O(log n).
  const Level* level(double z) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct Reconstruction {
  TriangleMesh mesh;
  SkinReport report;
};

/// The invariants of `mesh`, a skin's mesh (Skin::mesh(), or assemble_mesh
/// of its snapshot) with `report` that skin's report, taken at the same
/// time: check_mesh's figures without testing pairs of triangles again. The
/// self-intersections are the pairs the slabs counted as they were built
/// (SlabReport::crossing_pairs); the rest is check_mesh_topology, O(n log n).
///
/// Why that is the whole skin's count:
///  1. Within a slab, every tiled triangle (tube) and every triangle that is
///     neither horizontal nor vertical (a wall bent by a rounded crossing
///     point, or leaning to a joined piece's copy) was tested, with exact
///     predicates, against every triangle of the slab. The others are
///     horizontal triangles of constrained Delaunay triangulations at
///     mid-slab (shelves, the two sides of a gap: no two overlap, and they
///     meet a wall only along a constraint edge or at a vertex) and
///     vertical triangles over a contour edge or a constraint edge (walls,
///     rims): contours of a level are disjoint simple polygons, constraint
///     edges meet only at their ends, walls below mid-slab and above it
///     meet only there, and the steps of different groups stand over
///     disjoint regions. A tube shown simple by the argument of
///     tube_cannot_cross (skin.cpp) is not tested within itself, only
///     against the rest; a lone one, whose box meets no other group's,
///     not at all.
///  2. Between slabs: a slab lies between its two levels, so two slabs
///     meet only in the plane of a level they share. There a triangle has
///     one corner (a contour point) or one edge (a contour edge; checked as
///     the slab is built, SlabReport::seam_faults), and as the level's
///     contours are disjoint simple polygons, two triangles of the two
///     slabs meet only in a common point or edge of a contour: a vertex or
///     an edge the mesh shares between them.
///  3. An end cap triangulates its level's material in the level's plane;
///     it meets the contours only along its own edges and corners, hence
///     the slab beside it as in 2, and no other slab.
///  4. The skin's coordinates are float32 numbers (see Skin), so the exact
///     tests ran on the very coordinates a PLY or STL file stores; OFF and
///     OBJ print them exactly. (A level kept in double, see LevelReport,
///     makes write_mesh_file write the PLY in double and check the STL.)
/// A slab with a seam fault voids 2: the mesh is then tested whole.
MeshCheck check_skin(const TriangleMesh& mesh, const SkinReport& report);

/// One-shot reconstruction for the offline tool: sorts the levels by z
/// (duplicates are an error naming both lines), adds them, finishes.
Result<Reconstruction> reconstruct(const ContourSet& contours, const SkinOptions& options = {},
                                   std::shared_ptr<spdlog::logger> logger = nullptr);

}  // namespace lamina::reconstruct
