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

/// One-shot reconstruction for the offline tool: sorts the levels by z
/// (duplicates are an error naming both lines), adds them, finishes.
Result<Reconstruction> reconstruct(const ContourSet& contours, const SkinOptions& options = {},
                                   std::shared_ptr<spdlog::logger> logger = nullptr);

}  // namespace lamina::reconstruct
