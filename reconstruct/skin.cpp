#include "reconstruct/skin.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <exception>
#include <iterator>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include <spdlog/spdlog.h>

#include "reconstruct/branch.hpp"
#include "reconstruct/cap.hpp"
#include "reconstruct/correspondence.hpp"
#include "reconstruct/mesh_check.hpp"
#include "reconstruct/polygon_util.hpp"
#include "reconstruct/segment_index.hpp"
#include "reconstruct/tile_tube.hpp"
#include "reconstruct/tube_fold.hpp"

namespace lamina::reconstruct {
namespace {

struct StoredLevel {
  Level level;                      ///< its geometry: on the float32 grid (level.z too)
  double key = 0;                   ///< the z it was given: its name in the skin and in every report
  std::vector<std::uint32_t> base;  ///< first vertex index of each contour
  std::uint32_t vertex_count = 0;
  std::shared_ptr<const LevelVertices> vertices;  ///< the mesh's vertices of this level, shared by snapshots
  LevelReport report;
  long cap_euler = 0;               ///< Euler characteristic of its flat cap
};

struct StoredSlab {
  SlabMesh mesh;                    ///< while the slab is built; then moved into `shared`
  std::shared_ptr<const SlabMesh> shared;  ///< the stored slab's triangles, shared by snapshots
  SlabReport report;
  long euler_change = 0;
  // Filled cavities (see Skin): the triangles left out, and what the slab
  // reported before any cavity was filled through it.
  std::shared_ptr<const std::vector<std::uint32_t>> dropped;
  std::size_t built_warnings = 0;
  long built_euler_change = 0;
  // Which triangle is across each edge, built the first time a cavity
  // search enters the slab (the slab never changes after).
  struct Adjacency {
    static constexpr std::uint32_t k_none = 0xffffffffu;  ///< a contour edge: the other side is the next slab
    static constexpr std::uint32_t k_bad = 0xfffffffeu;   ///< not on exactly two triangles
    std::vector<std::array<std::uint32_t, 3>> across;     ///< per triangle, edge k = corners k, k+1
    std::unordered_map<std::uint64_t, std::uint32_t> contour_edge;  ///< (sorted refs) -> its triangle
  };
  mutable std::shared_ptr<const Adjacency> adjacency;
};

std::uint64_t edge_key(VertexRef a, VertexRef b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | b;
}

const StoredSlab::Adjacency& adjacency_of(const StoredSlab& slab) {
  if (slab.adjacency) return *slab.adjacency;
  auto adjacency = std::make_shared<StoredSlab::Adjacency>();
  const auto& triangles = slab.shared->triangles;
  adjacency->across.assign(triangles.size(), {StoredSlab::Adjacency::k_none, StoredSlab::Adjacency::k_none,
                                              StoredSlab::Adjacency::k_none});
  std::unordered_map<std::uint64_t, std::pair<std::uint32_t, int>> first;  // edge -> (triangle * 3 + k, uses)
  first.reserve(2 * triangles.size());
  for (std::uint32_t t = 0; t < triangles.size(); ++t)
    for (std::uint32_t k = 0; k < 3; ++k) {
      const VertexRef a = triangles[t][k], b = triangles[t][(k + 1) % 3];
      if (tag_of(a) == tag_of(b) && tag_of(a) != k_own_vertex) {
        const auto [it, inserted] = adjacency->contour_edge.emplace(edge_key(a, b), t);
        if (!inserted) it->second = StoredSlab::Adjacency::k_bad;
        continue;
      }
      auto [it, inserted] = first.try_emplace(edge_key(a, b), std::pair{3 * t + k, 1});
      if (inserted) continue;
      const std::uint32_t other = it->second.first / 3, other_k = it->second.first % 3;
      if (++it->second.second == 2) {
        adjacency->across[t][k] = other;
        adjacency->across[other][other_k] = t;
      } else {
        adjacency->across[t][k] = StoredSlab::Adjacency::k_bad;
        adjacency->across[other][other_k] = StoredSlab::Adjacency::k_bad;
      }
    }
  for (const auto& [edge, use] : first)
    if (use.second == 1) adjacency->across[use.first / 3][use.first % 3] = StoredSlab::Adjacency::k_bad;
  slab.adjacency = std::move(adjacency);
  return *slab.adjacency;
}

// A closed shell of hole walls and shelves facing inwards (negative
// volume): a void the skin fills (see Skin).
struct Cavity {
  std::map<double, std::vector<std::uint32_t>> triangles;  ///< by slab (lower z), increasing
  std::set<std::pair<double, std::size_t>> contours;       ///< (level z, contour) of its walls
  double warned_slab = 0;           ///< lower z of the slab whose report names it
  long euler = 0;                   ///< V - E + F of the shell (a sphere: 2)
  Warning warning;
};

std::string number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", v);
  return buffer;
}

StoredLevel store_level(Level level, double key) {
  StoredLevel s;
  s.level = std::move(level);
  s.key = key;
  const Level& l = s.level;
  auto vertices = std::make_shared<LevelVertices>();
  vertices->z = l.z;
  for (const Contour& c : l.contours) {
    s.base.push_back(s.vertex_count);
    s.vertex_count += static_cast<std::uint32_t>(c.points.size());
    vertices->points.insert(vertices->points.end(), c.points.begin(), c.points.end());
  }
  vertices->base = s.base;
  s.vertices = std::move(vertices);
  LevelReport& r = s.report;
  r.z = key;
  r.source_line = l.source_line;
  r.contours = l.contours.size();
  r.points = s.vertex_count;
  for (const ForestNode& node : l.forest.nodes) {
    if (node.kind == WallKind::kOuter) ++r.outer_walls; else ++r.holes;
    r.max_depth = std::max(r.max_depth, node.depth);
  }
  r.material_area_mm2 = material_area(l.forest);
  r.repairs = l.repairs;
  r.warnings = l.warnings;
  // A flat cap is the level's material region: one disc per outer wall
  // minus one per hole.
  s.cap_euler = static_cast<long>(r.outer_walls) - static_cast<long>(r.holes);
  return s;
}

std::vector<std::size_t> input_indices(const Level& level, const std::vector<std::size_t>& contours) {
  std::vector<std::size_t> out;
  for (std::size_t c : contours) out.push_back(level.contours[c].input_index);
  std::sort(out.begin(), out.end());
  return out;
}

std::size_t non_manifold_own_edges(const SlabMesh& mesh, std::size_t first_triangle) {
  // The edges between own vertices, sorted: a run of one key is its uses
  // (a sort of a reused buffer costs less than a node per edge).
  thread_local std::vector<std::uint64_t> keys;
  keys.clear();
  for (std::size_t t = first_triangle; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      VertexRef a = mesh.triangles[t][static_cast<std::size_t>(k)], b = mesh.triangles[t][static_cast<std::size_t>((k + 1) % 3)];
      if (tag_of(a) != k_own_vertex || tag_of(b) != k_own_vertex) continue;
      if (a > b) std::swap(a, b);
      keys.push_back((static_cast<std::uint64_t>(a) << 32) | b);
    }
  std::sort(keys.begin(), keys.end());
  std::size_t bad = 0;
  for (std::size_t i = 0, j = 0; i < keys.size(); i = j) {
    while (j < keys.size() && keys[j] == keys[i]) ++j;
    bad += j - i != 2;
  }
  return bad;
}

// Whether the triangles from `first` on form a surface whose boundary is
// exactly the lower contour (vertices lower_base.. + count) and the upper
// one: each of their edges on one triangle, every other edge on two.
bool bounded_by(const SlabMesh& mesh, std::size_t first_triangle, std::uint32_t lower_base, std::size_t lower_count,
                std::uint32_t upper_base, std::size_t upper_count) {
  std::unordered_map<std::uint64_t, int> uses;
  auto key = [](VertexRef a, VertexRef b) {
    if (a > b) std::swap(a, b);
    return (static_cast<std::uint64_t>(a) << 32) | b;
  };
  for (std::size_t t = first_triangle; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      ++uses[key(mesh.triangles[t][static_cast<std::size_t>(k)], mesh.triangles[t][static_cast<std::size_t>((k + 1) % 3)])];
  std::size_t contour_edges = 0;
  for (auto [tag, base, count] : {std::tuple{k_lower_vertex, lower_base, lower_count},
                                  std::tuple{k_upper_vertex, upper_base, upper_count}})
    for (std::size_t i = 0; i < count; ++i) {
      const auto a = tag | (base + static_cast<std::uint32_t>(i));
      const auto b = tag | (base + static_cast<std::uint32_t>((i + 1) % count));
      const auto it = uses.find(key(a, b));
      if (it == uses.end() || it->second != 1) return false;
      ++contour_edges;
    }
  std::size_t once = 0;
  for (const auto& [edge, count] : uses) {
    if (count == 1) ++once;
    else if (count != 2) return false;
  }
  return once == contour_edges;
}

// Whether the triangles from `first` on are one annulus per tube (l, u) of
// `tubes`, bounded by exactly contour l of the lower level and contour u of
// the upper one: every edge on two triangles but the contours' edges (on
// one), one edge-connected component per tube holding both its contours,
// and V - E + F = 0 for each (a connected surface with two boundary loops
// and no handle).
bool annuli_of(const SlabMesh& mesh, std::size_t first_triangle, const std::vector<std::pair<std::size_t, std::size_t>>& tubes,
               const std::vector<std::uint32_t>& lower_base, const std::vector<std::uint32_t>& upper_base,
               const Level& lower, const Level& upper) {
  const std::size_t count = mesh.triangles.size() - first_triangle;
  if (count == 0) return false;
  auto key = [](VertexRef a, VertexRef b) {
    if (a > b) std::swap(a, b);
    return (static_cast<std::uint64_t>(a) << 32) | b;
  };
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> uses;  // edge -> triangles (local)
  for (std::size_t t = 0; t < count; ++t)
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& tri = mesh.triangles[first_triangle + t];
      uses[key(tri[k], tri[(k + 1) % 3])].push_back(static_cast<std::uint32_t>(t));
    }
  std::vector<std::size_t> parent(count);
  std::iota(parent.begin(), parent.end(), std::size_t{0});
  auto find = [&](std::size_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  std::size_t once = 0;
  for (const auto& [edge, on] : uses) {
    if (on.size() == 1) ++once;
    else if (on.size() == 2) parent[find(on[0])] = find(on[1]);
    else return false;
  }
  // The contours' edges: on one triangle each; their component per tube.
  std::size_t contour_edges = 0;
  std::vector<std::size_t> component_of_tube;
  for (const auto& [l, u] : tubes) {
    std::size_t component = count;  // none yet
    for (auto [tag, base, n] : {std::tuple{k_lower_vertex, lower_base[l], lower.contours[l].points.size()},
                                std::tuple{k_upper_vertex, upper_base[u], upper.contours[u].points.size()}})
      for (std::size_t i = 0; i < n; ++i) {
        const auto it = uses.find(key(tag | (base + static_cast<std::uint32_t>(i)),
                                      tag | (base + static_cast<std::uint32_t>((i + 1) % n))));
        if (it == uses.end() || it->second.size() != 1) return false;
        const std::size_t c = find(it->second[0]);
        if (component == count) component = c;
        else if (c != component) return false;
        ++contour_edges;
      }
    if (std::find(component_of_tube.begin(), component_of_tube.end(), component) != component_of_tube.end()) return false;
    component_of_tube.push_back(component);
  }
  if (once != contour_edges) return false;
  // V - E + F per component; every triangle lies in a tube's component.
  std::unordered_map<std::size_t, long> euler;
  std::unordered_map<VertexRef, std::size_t> vertex_component;
  for (std::size_t t = 0; t < count; ++t) {
    const std::size_t c = find(t);
    if (std::find(component_of_tube.begin(), component_of_tube.end(), c) == component_of_tube.end()) return false;
    euler[c] += 1;
    for (VertexRef v : mesh.triangles[first_triangle + t])
      if (vertex_component.emplace(v, c).second) euler[c] += 1;
  }
  for (const auto& [edge, on] : uses) euler[find(on[0])] -= 1;
  return std::all_of(euler.begin(), euler.end(), [](const auto& e) { return e.second == 0; });
}

double signed_material(const Level& level, const std::vector<std::size_t>& contours) {
  double area = 0;
  for (std::size_t c : contours) {
    const ForestNode& node = level.forest.nodes[c];
    area += node.kind == WallKind::kOuter ? node.area : -node.area;
  }
  return area;
}

// A shelf much wider than the spacing: the surface is nearly flat there (a
// plateau); a level on or next to a flat face is not Morse, and shifting it
// by a fraction of the spacing makes the section well defined.
// A rung that runs this many level spacings the wrong way folds the tube;
// a smooth part's tubes stay well under it (the standing torus: 1.75).
constexpr double k_fold_spacings = 3;

// Replaces the folded tiling of tube l -> u (triangles from `first` on) by
// the step of build_branch (walls up to mid-slab, the shelves there), which
// never cuts through the part. Kept only when the step is an annulus like
// the tube it replaces, with every mid-slab edge on two triangles: where the
// two contours overlap in several pieces the step would add handles, and the
// folded tiling, whose topology is right, stays.
bool step_instead(const Level& lower, std::size_t l, const std::vector<std::uint32_t>& lower_base, const Level& upper,
                  std::size_t u, const std::vector<std::uint32_t>& upper_base, std::size_t first, SlabMesh& mesh) {
  const std::vector<std::array<VertexRef, 3>> tiling(mesh.triangles.begin() + static_cast<std::ptrdiff_t>(first),
                                                     mesh.triangles.end());
  const std::size_t own_vertices = mesh.vertices.size();
  mesh.triangles.resize(first);
  BranchOptions annulus;
  annulus.euler = 0;
  const BranchResult step = build_branch(lower, {l}, lower_base, upper, {u}, upper_base, mesh, annulus);
  if (step.added_vertices == 0 && euler_characteristic(mesh, first) == 0 &&
      bounded_by(mesh, first, lower_base[l], lower.contours[l].points.size(), upper_base[u],
                 upper.contours[u].points.size()))
    return true;
  mesh.triangles.resize(first);
  mesh.vertices.resize(own_vertices);
  mesh.triangles.insert(mesh.triangles.end(), tiling.begin(), tiling.end());
  return false;
}

// A tube whose tiling folds through material: one level has a slot or
// an overhang that the other does not (it closes between them).
Warning fold_warning(double lower_z, double upper_z, const TubeFold& fold, bool stepped) {
  const double z_mid = 0.5 * (lower_z + upper_z);
  return {WarningKind::kNonSimpleSlab, lower_z, SuggestedAction::kInsertLevel, z_mid,
          "slab " + number(lower_z) + ".." + number(upper_z) + ": the tube cannot be tiled without cutting through " +
              "the part (" + std::to_string(fold.rungs) + " folded rungs, the worst " + number(fold.worst_mm) +
              " mm near (" + number(fold.where.x) + ", " + number(fold.where.y) + ")): a slot or overhang closes " +
              "between the levels; " + (stepped ? "built as a step at mid-slab" : "left folded (a step would change the topology)") +
              "; insert a level at z=" + number(z_mid)};
}

// The two levels' regions overlap in more pieces than the transition
// allows (a thin tilted wall whose sections touch at both ends): the extra
// pieces were built as a gap, not glue.
Warning overlap_warning(double lower_z, double upper_z, std::size_t pieces) {
  const double z_mid = 0.5 * (lower_z + upper_z);
  return {WarningKind::kNonSimpleSlab, lower_z, SuggestedAction::kInsertLevel, z_mid,
          "slab " + number(lower_z) + ".." + number(upper_z) + ": the two levels overlap in " + std::to_string(pieces) +
              " more pieces than the transition allows (a thin wall tilted by more than its thickness); built as a " +
              "gap at mid-slab so as not to add a handle; insert a level at z=" + number(z_mid)};
}

// Tubes whose tiling crossed itself or a neighbouring tube of the slab.
Warning crossing_warning(double lower_z, double upper_z, std::size_t pairs, const Point2& where, bool stepped) {
  const double z_mid = 0.5 * (lower_z + upper_z);
  return {WarningKind::kNonSimpleSlab, lower_z, SuggestedAction::kInsertLevel, z_mid,
          "slab " + number(lower_z) + ".." + number(upper_z) + ": the tiling of a tube crosses itself or a neighbour (" +
              std::to_string(pairs) + " pairs of triangles, near (" + number(where.x) + ", " + number(where.y) +
              ")): a narrow bay, spike or wall of one level that the other has not; " +
              (stepped ? "built as a step at mid-slab" : "left crossed (a step would change the topology)") +
              "; insert a level at z=" + number(z_mid)};
}

Warning plateau_warning(double lower_z, double upper_z, double shelf) {
  const double spacing = upper_z - lower_z;
  return {WarningKind::kPlateau, lower_z, SuggestedAction::kShiftLevel, lower_z + 0.25 * spacing,
          "slab " + number(lower_z) + ".." + number(upper_z) + ": a flat shelf of " + number(shelf) +
              " mm^2 (a plateau: a face nearly parallel to the levels); shift the nearer level off the face"};
}

// Where the tilings of a slab cross (the pairs of triangles that intersect),
// and the groups to build as steps instead.
struct Crossings {
  std::vector<char> step;               ///< per group: build as a step at mid-slab
  std::vector<std::size_t> pairs;       ///< per group: crossing pairs that made it a step
  std::vector<Point2> where;            ///< per group: a point of one of them
};

StoredSlab build_slab_pass(const StoredLevel& lower, const StoredLevel& upper, const SkinOptions& options,
                           const Correspondence& correspondence, const Crossings& crossings,
                           std::vector<std::size_t>& group_first, std::vector<bool>& tiled) {
  StoredSlab slab;
  SlabReport& report = slab.report;
  report.lower_z = lower.key;
  report.upper_z = upper.key;
  const double spacing = upper.level.z - lower.level.z;  // as built (the report names levels by their keys)
  const double z_mid = 0.5 * (lower.key + upper.key);
  std::size_t critical_groups = 0;
  TubeOptions tube;
  tube.band = options.tube_band;
  group_first.clear();
  tiled.clear();
  for (std::size_t g = 0; g < correspondence.groups.size(); ++g) {
    tiled.resize(slab.mesh.triangles.size(), false);
    const Group& group = correspondence.groups[g];
    group_first.push_back(slab.mesh.triangles.size());
    Transition t;
    t.kind = group.kind;
    t.lower_contours = input_indices(lower.level, group.lower_contours);
    t.upper_contours = input_indices(upper.level, group.upper_contours);
    t.ambiguous = group.kind == TransitionKind::kComplex;
    t.iou = group.iou;
    t.joined = !group.joins.empty();
    for (const Join& join : group.joins) t.join_gap_mm = std::max(t.join_gap_mm, join.gap_mm);
    bool stepped_group = false;
    if (group.kind == TransitionKind::kTube && crossings.step[g]) {
      // The tiling crossed itself or a neighbour (see build_slab): the step
      // of the whole group (walls of every contour up to mid-slab, shelves
      // there) is free of crossings, and is kept when it is an annulus per
      // tube like the tiling it replaces.
      const std::size_t first = slab.mesh.triangles.size();
      const std::size_t own_vertices = slab.mesh.vertices.size();
      const BranchResult step = build_branch(lower.level, group.lower_contours, lower.base, upper.level,
                                             group.upper_contours, upper.base, slab.mesh);
      stepped_group = step.added_vertices == 0 && annuli_of(slab.mesh, first, group.tubes, lower.base, upper.base,
                                                            lower.level, upper.level);
      if (!stepped_group) {
        slab.mesh.triangles.resize(first);
        slab.mesh.vertices.resize(own_vertices);
      }
      report.warnings.push_back(crossing_warning(lower.key, upper.key, crossings.pairs[g], crossings.where[g],
                                                 stepped_group));
    }
    if (group.kind == TransitionKind::kTube && !stepped_group) {
      tube.align_centroids = group.by_shape || !group.joins.empty();
      for (const auto& [l, u] : group.tubes) {
        tiled.resize(slab.mesh.triangles.size(), false);
        const std::size_t first = slab.mesh.triangles.size();
        tile_tube(lower.level.contours[l].points, lower.level.z, lower.base[l], upper.level.contours[u].points,
                  upper.level.z, upper.base[u], slab.mesh, tube);
        tiled.resize(slab.mesh.triangles.size(), true);
        // Sections that do not overlap (paired by shape, joined) cannot be
        // told to fold by where their rungs run: their tube is a sheared one.
        if (tube.align_centroids) continue;
        const TubeFold fold = find_tube_folds(lower.level.contours[l].points, lower.base[l],
                                              upper.level.contours[u].points, upper.base[u], slab.mesh, first,
                                              k_fold_spacings * spacing);
        if (fold.rungs == 0) continue;
        // A tube of a wall with holes is stepped only with them: not here.
        const bool stepped = group.tubes.size() == 1 &&
                             step_instead(lower.level, l, lower.base, upper.level, u, upper.base, first, slab.mesh);
        tiled.resize(first);
        tiled.resize(slab.mesh.triangles.size(), !stepped);
        report.warnings.push_back(fold_warning(lower.key, upper.key, fold, stepped));
      }
      // The shelf of a tube is at least the change of its area.
      const double lower_area = signed_material(lower.level, group.lower_contours);
      const double upper_area = signed_material(upper.level, group.upper_contours);
      const double shelf = std::abs(lower_area - upper_area);
      const double side = std::max(lower_area, upper_area);
      if (side > 0 && shelf > options.plateau_fraction * side && std::sqrt(shelf) > 10 * spacing)
        report.warnings.push_back(plateau_warning(lower.key, upper.key, shelf));
    } else if (group.kind != TransitionKind::kTube) {
      ++critical_groups;
      const std::size_t first_triangle = slab.mesh.triangles.size();
      // The surface the transition implies: checked, and repaired where the
      // two levels overlap in more pieces than it allows (see branch.hpp).
      BranchOptions implied;
      if (group.kind == TransitionKind::kBirth || group.kind == TransitionKind::kDeath)
        implied.euler = 2 - static_cast<long>((group.kind == TransitionKind::kBirth ? group.upper_contours : group.lower_contours).size());
      else if (group.kind != TransitionKind::kComplex)
        implied.euler = euler_change(group.kind);
      implied.lower_shift = group.lower_shift;
      implied.upper_shift = group.upper_shift;
      const BranchResult branch = build_branch(lower.level, group.lower_contours, lower.base, upper.level,
                                               group.upper_contours, upper.base, slab.mesh, implied);
      // The leaning walls of a joined piece are tested like tilings: no
      // construction keeps them apart from the rest.
      // So are the shelves of an overlay that needed extra points: rounded
      // to float32, those may fold a shelf triangle over its neighbour.
      if (!group.lower_shift.empty() || !group.upper_shift.empty() || branch.added_vertices > 0)
        tiled.resize(slab.mesh.triangles.size(), true);
      if (branch.separated_overlaps > 0)
        report.warnings.push_back(overlap_warning(lower.key, upper.key, branch.separated_overlaps));
      const double lower_area = branch.lower_only_area + branch.common_area;
      const double upper_area = branch.upper_only_area + branch.common_area;
      if (lower_area + upper_area - branch.common_area > 0)
        t.iou = branch.common_area / (lower_area + upper_area - branch.common_area);
      // Mid-slab edges must bound exactly two triangles. More means the
      // two levels' regions touch along a curve without overlapping (a
      // contour repeated exactly as a hole of the other level): the solid
      // itself is not a manifold there.
      const std::size_t contacts = non_manifold_own_edges(slab.mesh, first_triangle);
      if (contacts > 0) {
        report.warnings.push_back({WarningKind::kNumeric, lower.key, SuggestedAction::kShiftLevel,
                                   lower.key + 0.25 * spacing,
                                   "slab " + number(lower.key) + ".." + number(upper.key) + ": " +
                                       std::to_string(contacts) + " mid-slab edges where the two levels' regions " +
                                       "touch without overlapping (not a manifold); shift a level"});
      }
      if (branch.added_vertices > 0) {
        report.warnings.push_back({WarningKind::kNumeric, lower.key, SuggestedAction::kShiftLevel,
                                   lower.key + 0.25 * spacing,
                                   "slab " + number(lower.key) + ".." + number(upper.key) + ": the overlay of " +
                                       "the two levels needed " + std::to_string(branch.added_vertices) +
                                       " extra points (near-coincident walls); shift a level"});
      }
      const double shelf = std::max(branch.lower_only_area, branch.upper_only_area);
      const double side = branch.lower_only_area >= branch.upper_only_area ? lower_area : upper_area;
      if (side > 0 && shelf > options.plateau_fraction * side && std::sqrt(shelf) > 10 * spacing)
        report.warnings.push_back(plateau_warning(lower.key, upper.key, shelf));
    }
    if (group.by_shape) {
      report.warnings.push_back({WarningKind::kNonSimpleSlab, lower.key, SuggestedAction::kInsertLevel, z_mid,
                                 "slab " + number(lower.key) + ".." + number(upper.key) +
                                     ": contours do not overlap between the levels (a large sideways shift); paired by "
                                     "shape likeness: insert a level to confirm"});
    }
    if (group.kind == TransitionKind::kBirth || group.kind == TransitionKind::kDeath) {
      const auto& pieces = group.kind == TransitionKind::kBirth ? group.upper_contours : group.lower_contours;
      slab.euler_change += 2 - static_cast<long>(pieces.size());  // a disc minus its holes
    } else {
      slab.euler_change += euler_change(group.kind);
    }
    report.ambiguous = report.ambiguous || t.ambiguous;
    report.transitions.push_back(std::move(t));
  }
  for (const NearMiss& miss : correspondence.near_misses) {
    report.warnings.push_back(
        {WarningKind::kNonSimpleSlab, lower.key, SuggestedAction::kInsertLevel, z_mid,
         "slab " + number(lower.key) + ".." + number(upper.key) + ": a section of the level at z=" + number(miss.lower ? lower.key : upper.key) +
             " near (" + number(miss.where.x) + ", " + number(miss.where.y) + ") overlaps nothing at z=" + number(miss.lower ? upper.key : lower.key) +
             "; the nearest section there is " + number(miss.gap_mm) + " mm (" + number(miss.gap_mm / spacing) +
             " spacings) away, " +
             (miss.thin ? "beyond the join reach of " + number(options.join_reach_spacings) + " spacings"
                        : "and neither is thin (" + number(options.join_width_spacings) + " spacings wide at most)") +
             ": not joined (an end of the part there); insert a level at z=" + number(z_mid)});
  }
  if (critical_groups > 1 || report.ambiguous) {
    report.warnings.push_back({WarningKind::kNonSimpleSlab, lower.key, SuggestedAction::kInsertLevel, z_mid,
                               "slab " + number(lower.key) + ".." + number(upper.key) + ": " +
                                   std::to_string(critical_groups) + " critical transitions" +
                                   (report.ambiguous ? " including an n:m one" : "") +
                                   " between two levels: insert a level at z=" + number(z_mid)});
  }
  tiled.resize(slab.mesh.triangles.size(), false);
  report.triangles = slab.mesh.triangles.size();
  return slab;
}

// What the slab reports before any cavity is filled through it.
StoredSlab built(StoredSlab slab) {
  slab.built_warnings = slab.report.warnings.size();
  slab.built_euler_change = slab.euler_change;
  return slab;
}

// The slab's triangles as a mesh of their own: the lower level's points,
// the upper level's, then the slab's own vertices.
TriangleMesh slab_soup(const StoredLevel& lower, const StoredLevel& upper, const SlabMesh& mesh) {
  TriangleMesh soup;
  soup.vertices.reserve(lower.vertex_count + upper.vertex_count + mesh.vertices.size());
  for (const Point2& p : lower.vertices->points) soup.vertices.push_back({p.x, p.y, lower.level.z});
  for (const Point2& p : upper.vertices->points) soup.vertices.push_back({p.x, p.y, upper.level.z});
  soup.vertices.insert(soup.vertices.end(), mesh.vertices.begin(), mesh.vertices.end());
  soup.triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    std::array<std::uint32_t, 3> resolved{};
    for (std::size_t k = 0; k < 3; ++k) {
      const VertexRef r = t[k];
      const std::uint32_t base = tag_of(r) == k_lower_vertex ? 0
                                 : tag_of(r) == k_upper_vertex ? lower.vertex_count
                                                               : lower.vertex_count + upper.vertex_count;
      resolved[k] = base + index_of(r);
    }
    soup.triangles.push_back(resolved);
  }
  return soup;
}

// Whether a slab that is one tube's tiling cannot cross itself, shown
// without testing pairs: every triangle has an edge on one level and its
// apex on the other, and at each height between them the triangles' section
// is a closed polygon whose vertices move straight from the lower contour to
// the upper one. When a centre c lies strictly on the same side of every
// triangle's base edge and of the parallel to it through the apex, every
// edge of every such polygon turns the same way around c, so each polygon
// is star-shaped around c and simple: no two triangles meet between the
// levels (and the contours themselves are simple). The centre tried is the
// lower contour's centroid; most sections of a part are star-shaped about
// it, and anything else gets the full test.
bool tube_cannot_cross(const TriangleMesh& soup, std::size_t first, std::size_t end, const Point2& c) {
  if (first >= end) return false;
  const auto tube = std::span(soup.triangles).subspan(first, end - first);
  double z_lower = soup.vertices[tube[0][0]].z;
  for (const auto& t : tube)
    for (std::uint32_t v : t) z_lower = std::min(z_lower, soup.vertices[v].z);
  int sign = 0;
  for (const auto& t : tube) {
    // The base: the two vertices at one height, in the triangle's order.
    int apex = -1;
    for (int k = 0; k < 3; ++k)
      if (soup.vertices[t[(k + 1) % 3]].z == soup.vertices[t[(k + 2) % 3]].z &&
          soup.vertices[t[k]].z != soup.vertices[t[(k + 1) % 3]].z)
        apex = k;
    if (apex < 0) return false;
    const Point3& p = soup.vertices[t[(apex + 1) % 3]];
    const Point3& q = soup.vertices[t[(apex + 2) % 3]];
    const Point3& r = soup.vertices[t[apex]];
    const double ex = q.x - p.x, ey = q.y - p.y;
    const double base = ex * (c.y - p.y) - ey * (c.x - p.x);  // c left of p->q: > 0
    const double through_apex = ex * (c.y - r.y) - ey * (c.x - r.x);
    // A margin well above the rounding of these products.
    const double margin = 1e-9 * (std::abs(ex) + std::abs(ey)) *
                          (std::abs(c.x - p.x) + std::abs(c.y - p.y) + std::abs(c.x - r.x) + std::abs(c.y - r.y) + 1);
    // An outward triangle runs along its base edge on the lower level the
    // way the contour turns, and against it on the upper level.
    const int way = p.z == z_lower ? 1 : -1;
    const int s1 = way * (base > margin ? 1 : base < -margin ? -1 : 0);
    const int s2 = way * (through_apex > margin ? 1 : through_apex < -margin ? -1 : 0);
    if (s1 == 0 || s2 != s1 || (sign != 0 && s1 != sign)) return false;
    sign = s1;
  }
  return sign != 0;
}

// The triangles that need the pairwise test (against everything in the
// slab), see check_skin in skin.hpp for why the others cannot cross:
//   - the tiled ones (tubes), but not those of a lone tube that cannot
//     cross itself (tube_cannot_cross) and whose box, in plan, meets no
//     other group's (so nothing else can cross it);
//   - any other triangle that is neither horizontal (a shelf, a gap's top)
//     nor vertical (a wall over a contour edge, a rim): a wall bent by a
//     crossing point rounded off its edge, or leaning over to a joined
//     piece's shifted copy.
struct Suspects {
  std::vector<bool> among;           ///< to test against the whole slab
  std::vector<std::uint32_t> sheet;  ///< a tube shown not to cross itself: nonzero, one per tube
};

Suspects suspects(const StoredLevel& lower, const StoredLevel& upper, const SlabMesh& mesh,
                  const Correspondence& correspondence, const std::vector<std::size_t>& group_first,
                  std::vector<bool> tiled) {
  const std::size_t groups = group_first.size();
  auto end_of = [&](std::size_t g) { return g + 1 < groups ? group_first[g + 1] : mesh.triangles.size(); };
  auto position = [&](VertexRef r) -> Point3 {
    const std::uint32_t i = index_of(r);
    if (tag_of(r) == k_own_vertex) return mesh.vertices[i];
    const StoredLevel& level = tag_of(r) == k_lower_vertex ? lower : upper;
    const Point2& p = level.vertices->points[i];
    return {p.x, p.y, level.level.z};
  };
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (tiled[t]) continue;
    const auto& tri = mesh.triangles[t];
    const Point3 a = position(tri[0]), b = position(tri[1]), c = position(tri[2]);
    const bool horizontal = a.z == b.z && b.z == c.z;
    const bool vertical = orientation({a.x, a.y}, {b.x, b.y}, {c.x, c.y}) == 0;
    if (!horizontal && !vertical) tiled[t] = true;
  }
  std::vector<PlanBox> boxes(groups, PlanBox{INFINITY, INFINITY, -INFINITY, -INFINITY});
  for (std::size_t g = 0; g < groups; ++g)
    for (std::size_t t = group_first[g]; t < end_of(g); ++t)
      for (VertexRef v : mesh.triangles[t]) {
        const Point3 p = position(v);
        boxes[g].x0 = std::min(boxes[g].x0, p.x), boxes[g].x1 = std::max(boxes[g].x1, p.x);
        boxes[g].y0 = std::min(boxes[g].y0, p.y), boxes[g].y1 = std::max(boxes[g].y1, p.y);
      }
  std::vector<char> crowded(groups, 0);  // its box meets another group's
  for (const auto& [g, o] : overlapping_boxes(boxes)) {
    if (group_first[g] == end_of(g) || group_first[o] == end_of(o)) continue;
    crowded[g] = crowded[o] = 1;
  }
  TriangleMesh soup;  // only a lone tube's triangles, for tube_cannot_cross
  for (std::size_t g = 0; g < groups; ++g) {
    const auto& group = correspondence.groups[g];
    const std::size_t first = group_first[g], end = end_of(g);
    if (group.kind != TransitionKind::kTube || group.tubes.size() != 1 || first == end || crowded[g]) continue;
    if (!std::all_of(tiled.begin() + static_cast<std::ptrdiff_t>(first), tiled.begin() + static_cast<std::ptrdiff_t>(end),
                     [](bool b) { return b; }))
      continue;
    soup.vertices.clear();
    soup.triangles.clear();
    for (std::size_t t = first; t < end; ++t) {
      const auto base = static_cast<std::uint32_t>(soup.vertices.size());
      for (VertexRef v : mesh.triangles[t]) soup.vertices.push_back(position(v));
      soup.triangles.push_back({base, base + 1, base + 2});
    }
    if (tube_cannot_cross(soup, 0, soup.triangles.size(), centroid(lower.level.contours[group.tubes[0].first].points)))
      std::fill(tiled.begin() + static_cast<std::ptrdiff_t>(first), tiled.begin() + static_cast<std::ptrdiff_t>(end), false);
  }
  // The tubes still to test (a wall and its holes, neighbours): those that
  // cannot cross themselves need no test within themselves, only against
  // the rest. A tiled triangle belongs to the tube of its two contours.
  Suspects out{std::move(tiled), std::vector<std::uint32_t>(mesh.triangles.size(), 0)};
  auto contour_of = [](const StoredLevel& level, std::uint32_t i) {
    return static_cast<std::uint32_t>(std::upper_bound(level.base.begin(), level.base.end(), i) - level.base.begin()) - 1;
  };
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::uint32_t>> tubes;
  for (std::size_t g = 0; g < groups; ++g) {
    if (correspondence.groups[g].kind != TransitionKind::kTube) continue;
    for (std::size_t t = group_first[g]; t < end_of(g); ++t) {
      if (!out.among[t]) continue;
      std::uint32_t l = UINT32_MAX, u = UINT32_MAX;
      for (VertexRef v : mesh.triangles[t]) {
        if (tag_of(v) == k_lower_vertex) l = contour_of(lower, index_of(v));
        else if (tag_of(v) == k_upper_vertex) u = contour_of(upper, index_of(v));
      }
      if (l != UINT32_MAX && u != UINT32_MAX) tubes[{l, u}].push_back(static_cast<std::uint32_t>(t));
    }
  }
  std::uint32_t next_sheet = 1;
  for (const auto& [pair, triangles] : tubes) {
    soup.vertices.clear();
    soup.triangles.clear();
    for (std::uint32_t t : triangles) {
      const auto base = static_cast<std::uint32_t>(soup.vertices.size());
      for (VertexRef v : mesh.triangles[t]) soup.vertices.push_back(position(v));
      soup.triangles.push_back({base, base + 1, base + 2});
    }
    if (!tube_cannot_cross(soup, 0, soup.triangles.size(), centroid(lower.level.contours[pair.first].points))) continue;
    for (std::uint32_t t : triangles) out.sheet[t] = next_sheet;
    ++next_sheet;
  }
  return out;
}

// Builds the slab; where triangles of its tubes cross (a tiling that folds
// over itself, or over a neighbouring tube, in less than the tiling can
// resolve: a narrow bay or spike of one level that the other has not), the
// groups concerned are built again as steps, which never cross (the walls
// are vertical at the contours, and the pieces of one level are disjoint).
// Only the tiled triangles are tested (against everything in the slab):
// steps cannot cross each other, and testing their coplanar shelves would
// cost most of the time in exact arithmetic.
// The slab is then checked again: stepping one group can uncover another
// tube's crossing of it. A crossing that remains (a step with another
// topology, or between steps of contours that touch) is reported.
// Triangles that break the seam rule check_skin relies on: an edge between
// two points of one level must be an edge of one of its contours, and no
// triangle has its three corners on one level.
std::size_t seam_faults(const StoredLevel& lower, const StoredLevel& upper, const SlabMesh& mesh) {
  auto contour_edge = [](const StoredLevel& level, std::uint32_t a, std::uint32_t b) {
    const auto contour = [&](std::uint32_t i) {
      return static_cast<std::size_t>(std::upper_bound(level.base.begin(), level.base.end(), i) - level.base.begin()) - 1;
    };
    const std::size_t c = contour(a);
    if (contour(b) != c) return false;
    const std::uint32_t n = static_cast<std::uint32_t>(level.level.contours[c].points.size());
    const std::uint32_t i = a - level.base[c], j = b - level.base[c];
    return (i + 1) % n == j || (j + 1) % n == i;
  };
  std::size_t faults = 0;
  for (const auto& t : mesh.triangles) {
    bool bad = tag_of(t[0]) != k_own_vertex && tag_of(t[0]) == tag_of(t[1]) && tag_of(t[1]) == tag_of(t[2]);
    for (std::size_t k = 0; k < 3 && !bad; ++k) {
      const VertexRef a = t[k], b = t[(k + 1) % 3];
      if (tag_of(a) != tag_of(b) || tag_of(a) == k_own_vertex) continue;
      bad = !contour_edge(tag_of(a) == k_lower_vertex ? lower : upper, index_of(a), index_of(b));
    }
    faults += bad;
  }
  return faults;
}

// One attempt at the slab: nullopt when a joined piece's tube crossed
// something (its join is then in `matching.no_join`, the reason in
// `dropped`, and the caller tries again).
std::optional<StoredSlab> build_slab_with(const StoredLevel& lower, const StoredLevel& upper, const SkinOptions& options,
                                          CorrespondenceOptions& matching, std::vector<Warning>& dropped) {
  const Correspondence correspondence = correspond(lower.level, upper.level, matching);
  const std::size_t groups = correspondence.groups.size();
  Crossings crossings;
  crossings.step.assign(groups, 0);
  crossings.pairs.assign(groups, 0);
  crossings.where.assign(groups, Point2{});
  std::vector<std::size_t> group_first;
  std::vector<bool> tiled;
  for (;;) {
    StoredSlab slab = build_slab_pass(lower, upper, options, correspondence, crossings, group_first, tiled);
    const Suspects suspect = suspects(lower, upper, slab.mesh, correspondence, group_first, tiled);
    if (std::find(suspect.among.begin(), suspect.among.end(), true) == suspect.among.end()) return slab;
    const TriangleMesh soup = slab_soup(lower, upper, slab.mesh);
    const auto pairs = intersecting_triangles(soup, suspect.among, suspect.sheet);
    if (pairs.empty()) return slab;
    auto group_of = [&](std::uint32_t t) {
      return static_cast<std::size_t>(std::upper_bound(group_first.begin(), group_first.end(), std::size_t{t}) -
                                      group_first.begin()) - 1;
    };
    // A joined piece whose tube crosses something is not joined after all:
    // the slab is built again without that join.
    bool rejoin = false;
    for (const auto& [a, b] : pairs)
      for (std::uint32_t t : {a, b})
        for (const Join& join : correspondence.groups[group_of(t)].joins) {
          const std::pair<bool, std::size_t> piece{join.lower, join.piece};
          if (std::find(matching.no_join.begin(), matching.no_join.end(), piece) != matching.no_join.end()) continue;
          matching.no_join.push_back(piece);
          // A tube's other end would otherwise join back the other way.
          if (join.shift.x == 0 && join.shift.y == 0) matching.no_join.push_back({!join.lower, join.to});
          rejoin = true;
          const Point3& p = soup.vertices[soup.triangles[t][0]];
          const double z_mid = 0.5 * (lower.key + upper.key);
          dropped.push_back({WarningKind::kNonSimpleSlab, lower.key, SuggestedAction::kInsertLevel, z_mid,
                             "slab " + number(lower.key) + ".." + number(upper.key) +
                                 ": the tube joining two sections " + number(join.gap_mm) + " mm apart crosses the skin near (" +
                                 number(p.x) + ", " + number(p.y) + "): not joined (an end of the part there); insert a level at z=" +
                                 number(z_mid)});
        }
    if (rejoin) return std::nullopt;
    // Tube groups with a crossing, not stepped yet: stepped from now on.
    std::vector<char> fresh(groups, 0);
    for (const auto& [a, b] : pairs)
      for (std::uint32_t t : {a, b}) {
        const std::size_t g = group_of(t);
        if (correspondence.groups[g].kind != TransitionKind::kTube || crossings.step[g]) continue;
        crossings.step[g] = fresh[g] = 1;
        crossings.where[g] = {soup.vertices[soup.triangles[t][0]].x, soup.vertices[soup.triangles[t][0]].y};
      }
    const bool changed = std::find(fresh.begin(), fresh.end(), 1) != fresh.end();
    for (const auto& [a, b] : pairs) {
      const std::size_t ga = group_of(a), gb = group_of(b);
      if (fresh[ga]) ++crossings.pairs[ga];
      if (gb != ga && fresh[gb]) ++crossings.pairs[gb];
    }
    if (!changed) {
      const Point3& p = soup.vertices[soup.triangles[pairs.front().first][0]];
      slab.report.warnings.push_back(
          {WarningKind::kNonSimpleSlab, lower.key, SuggestedAction::kInsertLevel, 0.5 * (lower.key + upper.key),
           "slab " + number(lower.key) + ".." + number(upper.key) + ": " + std::to_string(pairs.size()) +
               " pairs of triangles cross (the first near (" + number(p.x) + ", " + number(p.y) +
               ")) and no step separates them: the surface intersects itself there; insert a level at z=" +
               number(0.5 * (lower.key + upper.key))});
      slab.report.crossing_pairs = pairs.size();
      return slab;
    }
  }
}

StoredSlab build_slab(const StoredLevel& lower, const StoredLevel& upper, const SkinOptions& options) {
  CorrespondenceOptions matching;
  matching.join_reach_spacings = options.join_reach_spacings;
  matching.join_width_spacings = options.join_width_spacings;
  std::vector<Warning> dropped;  // joins whose tube crossed something
  for (;;) {
    std::optional<StoredSlab> slab = build_slab_with(lower, upper, options, matching, dropped);
    if (slab) {
      slab->report.seam_faults = seam_faults(lower, upper, slab->mesh);
      slab->report.warnings.insert(slab->report.warnings.end(), dropped.begin(), dropped.end());
      return built(std::move(*slab));
    }
  }
}

Error make_error(ErrorCode code, const RawLevel& level, std::string message) {
  Error e;
  e.code = code;
  e.z = level.z;
  e.level_line = level.source_line;
  e.message = "level z=" + number(level.z) + (level.source_line ? " (line " + std::to_string(level.source_line) + ")" : "") +
              ": " + std::move(message);
  return e;
}

}  // namespace

struct Skin::Impl {
  SkinOptions options;
  std::shared_ptr<spdlog::logger> logger;
  std::map<double, StoredLevel> levels;
  std::map<double, StoredSlab> slabs;  ///< by lower z
  std::vector<Cavity> cavities;        ///< filled
  bool finished = false;

  // A filled cavity spans at most this many slabs and triangles: the search
  // from a hole stops there (and the hole is left as it is).
  static constexpr std::size_t k_cavity_slabs = 8;
  static constexpr std::size_t k_cavity_triangles = 20000;

  static std::size_t contour_of(const StoredLevel& level, std::uint32_t index) {
    return static_cast<std::size_t>(std::upper_bound(level.base.begin(), level.base.end(), index) - level.base.begin()) - 1;
  }

  // The closed shell through the walls of hole `c` of the level at `z`,
  // when it is a cavity to fill: made of hole walls and shelves only (no
  // outer wall, no end level), facing inwards, spanning few slabs, with no
  // other contour inside its box.
  std::optional<Cavity> find_cavity(double z, std::size_t c) const {
    const StoredLevel& start = levels.at(z);
    if (start.level.forest.nodes[c].depth % 2 == 0) return std::nullopt;
    // Start on a wall of c: in the slab above the level, else below.
    double start_slab = z;
    VertexRef tag = k_lower_vertex;
    if (!slabs.count(z)) {
      const auto it = levels.find(z);
      if (it == levels.begin()) return std::nullopt;
      start_slab = std::prev(it)->first;
      tag = k_upper_vertex;
    }
    const auto& start_edges = adjacency_of(slabs.at(start_slab)).contour_edge;
    const auto first = start_edges.find(edge_key(tag | start.base[c], tag | (start.base[c] + 1)));
    if (first == start_edges.end() || first->second == StoredSlab::Adjacency::k_bad) return std::nullopt;

    Cavity cavity;
    std::map<double, std::unordered_set<std::uint32_t>> seen;
    std::vector<std::pair<double, std::uint32_t>> queue{{start_slab, first->second}};
    seen[start_slab].insert(first->second);
    std::size_t triangles = 0;
    std::unordered_set<std::uint64_t> vertices;  // (level or slab, index), for V - E + F
    std::map<double, int> ids;                   // levels and slabs by z: small numbers for the keys
    auto id = [&](double key_z, int kind) {
      const auto [it, inserted] = ids.try_emplace(key_z, static_cast<int>(ids.size()));
      return (static_cast<std::uint64_t>(kind) << 62) | (static_cast<std::uint64_t>(it->second) << 32);
    };
    const Point2 origin = start.vertices->points[start.base[c]];
    double volume = 0, x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300, z_lo = 1e300, z_hi = -1e300;
    while (!queue.empty()) {
      const auto [slab_z, t] = queue.back();
      queue.pop_back();
      const StoredSlab& slab = slabs.at(slab_z);
      const double upper_z = slab.report.upper_z;
      const StoredLevel& lower = levels.at(slab_z);
      const StoredLevel& upper = levels.at(upper_z);
      const auto& tri = slab.shared->triangles[t];
      std::array<Point3, 3> corner{};
      for (std::size_t k = 0; k < 3; ++k) {
        const VertexRef r = tri[k];
        const std::uint32_t i = index_of(r);
        if (tag_of(r) == k_own_vertex) {
          corner[k] = slab.shared->vertices[i];
          vertices.insert(id(slab_z, 2) | i);
          continue;
        }
        const StoredLevel& level = tag_of(r) == k_lower_vertex ? lower : upper;
        const std::size_t contour = contour_of(level, i);
        if (level.level.forest.nodes[contour].depth % 2 == 0) return std::nullopt;  // an outer wall: not a void's shell
        cavity.contours.insert({level.key, contour});
        const Point2& p = level.vertices->points[i];
        corner[k] = {p.x, p.y, level.level.z};
        vertices.insert(id(level.key, 1) | i);
        z_lo = std::min(z_lo, level.key), z_hi = std::max(z_hi, level.key);
      }
      for (const Point3& p : corner) x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
      const double ax = corner[0].x - origin.x, ay = corner[0].y - origin.y, az = corner[0].z - z;
      const double bx = corner[1].x - origin.x, by = corner[1].y - origin.y, bz = corner[1].z - z;
      const double cx = corner[2].x - origin.x, cy = corner[2].y - origin.y, cz = corner[2].z - z;
      volume += (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)) / 6.0;
      cavity.triangles[slab_z].push_back(t);
      if (++triangles > k_cavity_triangles || cavity.triangles.size() > k_cavity_slabs) return std::nullopt;
      const StoredSlab::Adjacency& adjacency = adjacency_of(slab);
      for (std::size_t k = 0; k < 3; ++k) {
        const VertexRef a = tri[k], b = tri[(k + 1) % 3];
        std::uint32_t next = adjacency.across[t][k];
        double next_slab = slab_z;
        if (next == StoredSlab::Adjacency::k_bad) return std::nullopt;  // not a manifold edge: leave it
        if (next == StoredSlab::Adjacency::k_none) {
          // A contour edge: the other side is in the neighbouring slab; none
          // at an end level (its cap: the shell is open there).
          VertexRef flipped = k_lower_vertex;
          if (tag_of(a) == k_lower_vertex) {
            const auto it = levels.find(slab_z);
            if (it == levels.begin()) return std::nullopt;
            next_slab = std::prev(it)->first;
            flipped = k_upper_vertex;
          } else {
            if (!slabs.count(upper_z)) return std::nullopt;
            next_slab = upper_z;
          }
          const auto& edges = adjacency_of(slabs.at(next_slab)).contour_edge;
          const auto it = edges.find(edge_key(flipped | index_of(a), flipped | index_of(b)));
          if (it == edges.end() || it->second == StoredSlab::Adjacency::k_bad) return std::nullopt;
          next = it->second;
        }
        if (seen[next_slab].insert(next).second) queue.push_back({next_slab, next});
      }
    }
    if (!(volume < 0)) return std::nullopt;
    // Nothing else inside: no other contour of its levels within its box.
    for (auto it = levels.lower_bound(z_lo); it != levels.end() && it->first <= z_hi; ++it)
      for (std::size_t k = 0; k < it->second.level.contours.size(); ++k) {
        if (cavity.contours.count({it->first, k})) continue;
        if (BoundingBox{x0, y0, x1, y1}.contains(bounding_box(it->second.level.contours[k].points))) return std::nullopt;
      }
    for (auto& [slab_z, list] : cavity.triangles) std::sort(list.begin(), list.end());
    // Closed: every edge on two triangles, E = 3F / 2.
    const long euler = static_cast<long>(vertices.size()) - static_cast<long>(triangles) / 2;
    cavity.euler = euler;
    cavity.warned_slab = cavity.triangles.rbegin()->first;
    const StoredSlab& warned = slabs.at(cavity.warned_slab);
    const double z_mid = 0.5 * (warned.report.lower_z + warned.report.upper_z);
    cavity.warning = {WarningKind::kNonSimpleSlab, warned.report.lower_z, SuggestedAction::kInsertLevel, z_mid,
                      "slab " + number(warned.report.lower_z) + ".." + number(warned.report.upper_z) + ": a hole of " +
                          (z_lo == z_hi ? "the level at z=" + number(z_lo)
                                        : "the levels z=" + number(z_lo) + ".." + number(z_hi)) +
                          " is closed above and below (a void of " + number(-volume) + " mm^3 near (" +
                          number(0.5 * (x0 + x1)) + ", " + number(0.5 * (y0 + y1)) +
                          ")); a probe cannot reach a void: the hole opens between the levels (a tunnel finer than " +
                          "the spacing); filled; insert a level at z=" + number(z_mid)};
    return cavity;
  }

  // After the slabs at `built` (lower z) were built: the cavities through
  // them are found again, from the holes of `around` (levels) and of the
  // cavities they replace; the slabs concerned get their triangles left
  // out, warnings and Euler change from the cavities through them.
  void refresh_cavities(const std::vector<double>& built, const std::vector<double>& around) {
    std::set<double> touched(built.begin(), built.end());
    std::vector<std::pair<double, std::size_t>> candidates;
    for (auto it = cavities.begin(); it != cavities.end();) {
      const bool stale = std::any_of(built.begin(), built.end(), [&](double z) { return it->triangles.count(z) > 0; });
      if (!stale) {
        ++it;
        continue;
      }
      for (const auto& [z, list] : it->triangles) touched.insert(z);
      candidates.insert(candidates.end(), it->contours.begin(), it->contours.end());
      it = cavities.erase(it);
    }
    for (double z : around) {
      const auto it = levels.find(z);
      if (it == levels.end()) continue;
      for (std::size_t c = 0; c < it->second.level.contours.size(); ++c)
        if (it->second.level.forest.nodes[c].depth % 2 == 1) candidates.push_back({z, c});
    }
    for (const auto& [z, c] : candidates) {
      if (!levels.count(z)) continue;
      const bool known = std::any_of(cavities.begin(), cavities.end(), [&](const Cavity& k) { return k.contours.count({z, c}) > 0; });
      if (known) continue;
      if (std::optional<Cavity> found = find_cavity(z, c)) {
        for (const auto& [slab_z, list] : found->triangles) touched.insert(slab_z);
        cavities.push_back(std::move(*found));
      }
    }
    for (double z : touched) {
      const auto it = slabs.find(z);
      if (it == slabs.end()) continue;
      StoredSlab& slab = it->second;
      slab.report.warnings.resize(slab.built_warnings);
      slab.euler_change = slab.built_euler_change;
      std::vector<std::uint32_t> dropped;
      for (const Cavity& cavity : cavities) {
        if (const auto list = cavity.triangles.find(z); list != cavity.triangles.end())
          dropped.insert(dropped.end(), list->second.begin(), list->second.end());
        if (cavity.warned_slab == z) {
          slab.report.warnings.push_back(cavity.warning);
          slab.euler_change -= cavity.euler;  // a closed component left out
        }
      }
      std::sort(dropped.begin(), dropped.end());
      slab.dropped = dropped.empty() ? nullptr : std::make_shared<const std::vector<std::uint32_t>>(std::move(dropped));
    }
  }

  void log_slab(const StoredSlab& slab) const {
    if (!logger) return;
    std::string kinds;
    for (const Transition& t : slab.report.transitions) kinds += std::string(kinds.empty() ? "" : ", ") + to_string(t.kind);
    logger->debug("slab {}..{}: {} triangles, transitions: {}{}", slab.report.lower_z, slab.report.upper_z,
                  slab.report.triangles, kinds, slab.report.ambiguous ? " (ambiguous)" : "");
    for (const Warning& w : slab.report.warnings) logger->warn("{}", w.message);
  }

  Status add(const RawLevel& raw, bool must_be_between) {
    Result<Level> prepared = prepare_level(raw, options.level);
    if (!prepared) return {prepared.error()};
    // The level keeps the z it was given as its name (reports, look-ups);
    // its geometry is at prepared.z, on the float32 grid.
    const double z = raw.z;
    if (levels.count(z)) {
      const StoredLevel& other = levels.at(z);
      return {make_error(ErrorCode::kDuplicateLevel, raw,
                         "a level with this z is already in the skin" +
                             (other.level.source_line ? " (line " + std::to_string(other.level.source_line) + ")" : std::string()) +
                             "; levels must have distinct z")};
    }
    auto above = levels.upper_bound(z);
    const bool has_above = above != levels.end();
    const bool has_below = above != levels.begin();
    for (bool below : {true, false}) {
      if (below ? !has_below : !has_above) continue;
      const StoredLevel& other = below ? std::prev(above)->second : above->second;
      if (other.level.z != prepared.value().z) continue;
      return {make_error(ErrorCode::kDuplicateLevel, raw,
                         "the level at z=" + number(other.key) + " is closer than float32 resolution (" +
                             "a PLY or STL file would put both at z=" + number(prepared.value().z) +
                             "); levels must be further apart")};
    }
    if (must_be_between && !(has_above && has_below)) {
      return {make_error(ErrorCode::kNotBetweenLevels, raw,
                         "insert_level needs a z strictly between two levels of the skin; use add_level at an end")};
    }
    StoredLevel stored = store_level(std::move(prepared.value()), z);
    // Build the new slabs before touching anything: a failure leaves the
    // skin as it was.
    std::optional<StoredSlab> lower_slab, upper_slab;
    try {
      if (has_below) lower_slab = build_slab(std::prev(above)->second, stored, options);
      if (has_above) upper_slab = build_slab(stored, above->second, options);
    } catch (const std::exception& exception) {
      return {make_error(ErrorCode::kGeometryFailure, raw,
                         std::string("the slab next to this level could not be built (") + exception.what() +
                             "); shift the level slightly")};
    }
    for (auto* slab : {&lower_slab, &upper_slab})
      if (*slab) (*slab)->shared = std::make_shared<const SlabMesh>(std::move((*slab)->mesh));
    if (has_below) {
      const double below_z = std::prev(above)->first;
      log_slab(*lower_slab);
      slabs.insert_or_assign(below_z, std::move(*lower_slab));  // replaces below..above when inserting
    }
    if (has_above) {
      log_slab(*upper_slab);
      slabs.insert_or_assign(z, std::move(*upper_slab));
    }
    if (logger)
      logger->debug("level z={}: {} contours, {} points", z, stored.report.contours, stored.report.points);
    levels.emplace(z, std::move(stored));
    std::vector<double> built, around{z};
    if (has_below) built.push_back(std::prev(levels.find(z))->first), around.push_back(built.back());
    if (has_above) built.push_back(z), around.push_back(std::next(levels.find(z))->first);
    refresh_cavities(built, around);
    for (double b : built)
      for (std::size_t w = slabs.at(b).built_warnings; w < slabs.at(b).report.warnings.size(); ++w)
        if (logger) logger->warn("{}", slabs.at(b).report.warnings[w].message);
    return {};
  }
};

Skin::Skin(SkinOptions options, std::shared_ptr<spdlog::logger> logger) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  impl_->logger = std::move(logger);
}
Skin::~Skin() = default;
Skin::Skin(Skin&&) noexcept = default;
Skin& Skin::operator=(Skin&&) noexcept = default;

Status Skin::add_level(const RawLevel& level) { return impl_->add(level, false); }
Status Skin::insert_level(const RawLevel& level) { return impl_->add(level, true); }

Status Skin::finish() {
  if (impl_->levels.size() < 2) {
    Error e;
    e.code = ErrorCode::kTooFewLevels;
    e.message = "a closed skin needs at least two levels (" + std::to_string(impl_->levels.size()) + " given)";
    return {e};
  }
  impl_->finished = true;
  return {};
}

bool Skin::finished() const noexcept { return impl_->finished; }
std::size_t Skin::level_count() const noexcept { return impl_->levels.size(); }

std::vector<double> Skin::level_z() const {
  std::vector<double> z;
  for (const auto& [key, level] : impl_->levels) z.push_back(key);
  return z;
}

std::size_t SkinMeshSnapshot::vertex_count() const {
  std::size_t n = 0;
  for (const auto& level : levels) n += level->points.size();
  for (const auto& slab : slabs) n += slab.mesh->vertices.size();
  return n;
}

std::size_t SkinMeshSnapshot::triangle_count() const {
  std::size_t n = 0;
  for (const auto& slab : slabs) n += slab.mesh->triangles.size() - (slab.dropped ? slab.dropped->size() : 0);
  for (const auto& cap : caps) n += cap.triangles.size();
  return n;
}

namespace {

void drop_unreferenced_vertices(TriangleMesh& mesh) {
  constexpr std::uint32_t k_unused = UINT32_MAX;
  std::vector<std::uint32_t> renumbered(mesh.vertices.size(), k_unused);
  for (const auto& t : mesh.triangles)
    for (std::uint32_t v : t) renumbered[v] = 0;
  if (std::find(renumbered.begin(), renumbered.end(), k_unused) == renumbered.end()) return;  // the usual case
  std::uint32_t kept = 0;
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (renumbered[v] == k_unused) continue;
    renumbered[v] = kept;
    mesh.vertices[kept++] = mesh.vertices[v];
  }
  mesh.vertices.resize(kept);
  for (auto& t : mesh.triangles)
    for (std::uint32_t& v : t) v = renumbered[v];
}

}  // namespace

TriangleMesh assemble_mesh(const SkinMeshSnapshot& snapshot) {
  TriangleMesh mesh;
  mesh.vertices.reserve(snapshot.vertex_count());
  mesh.triangles.reserve(snapshot.triangle_count());
  std::vector<std::uint32_t> offset;
  offset.reserve(snapshot.levels.size());
  for (const auto& level : snapshot.levels) {
    offset.push_back(static_cast<std::uint32_t>(mesh.vertices.size()));
    for (const Point2& p : level->points) mesh.vertices.push_back({p.x, p.y, level->z});
  }
  for (const auto& slab : snapshot.slabs) {
    const std::uint32_t lower = offset.at(slab.lower), upper = offset.at(slab.upper);
    const std::uint32_t own = static_cast<std::uint32_t>(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), slab.mesh->vertices.begin(), slab.mesh->vertices.end());
    const std::uint32_t* skip = slab.dropped ? slab.dropped->data() : nullptr;
    const std::uint32_t* skip_end = slab.dropped ? skip + slab.dropped->size() : nullptr;
    for (std::uint32_t index = 0; index < slab.mesh->triangles.size(); ++index) {
      if (skip != skip_end && *skip == index) {  // a filled cavity's
        ++skip;
        continue;
      }
      const auto& t = slab.mesh->triangles[index];
      std::array<std::uint32_t, 3> resolved{};
      for (int k = 0; k < 3; ++k) {
        const VertexRef r = t[static_cast<std::size_t>(k)];
        const std::uint32_t base = tag_of(r) == k_lower_vertex ? lower : tag_of(r) == k_upper_vertex ? upper : own;
        resolved[static_cast<std::size_t>(k)] = base + index_of(r);
      }
      mesh.triangles.push_back(resolved);
    }
  }
  for (const auto& cap : snapshot.caps) {
    const std::uint32_t base = offset.at(cap.level);
    for (const auto& t : cap.triangles) mesh.triangles.push_back({base + t[0], base + t[1], base + t[2]});
  }
  // The mesh keeps no vertex that no triangle uses: the points of a filled
  // cavity's hole contours, and those of a sliver contour a branch's gap
  // leaves out (rotor_small at 30 levels: two of 3 points, 1 mm across).
  drop_unreferenced_vertices(mesh);
  return mesh;
}

TriangleMesh Skin::mesh() const { return assemble_mesh(mesh_snapshot()); }

SkinMeshSnapshot Skin::mesh_snapshot() const {
  SkinMeshSnapshot snapshot;
  std::vector<double> level_z;  // increasing: a level's index is found by bisection
  level_z.reserve(impl_->levels.size());
  snapshot.levels.reserve(impl_->levels.size());
  for (const auto& [z, level] : impl_->levels) {
    level_z.push_back(z);
    snapshot.levels.push_back(level.vertices);
  }
  auto index = [&](double z) {
    return static_cast<std::size_t>(std::lower_bound(level_z.begin(), level_z.end(), z) - level_z.begin());
  };
  snapshot.slabs.reserve(impl_->slabs.size());
  for (const auto& [z, slab] : impl_->slabs)
    snapshot.slabs.push_back({index(slab.report.lower_z), index(slab.report.upper_z), slab.shared, slab.dropped});
  if (impl_->finished && impl_->levels.size() >= 2) {
    // Flat caps on the two end levels, facing down at the bottom and up at the top.
    auto cap = [&](const StoredLevel& level, bool facing_up) {
      CapInput input;
      for (const Contour& c : level.level.contours) input.points.insert(input.points.end(), c.points.begin(), c.points.end());
      for (std::size_t c = 0; c < level.level.contours.size(); ++c) {
        CapLoop loop;
        loop.ids.resize(level.level.contours[c].points.size());
        std::iota(loop.ids.begin(), loop.ids.end(), level.base[c]);
        input.loops.push_back(std::move(loop));
      }
      const CapOutput out = triangulate_regions(input);
      SkinMeshSnapshot::Cap piece;
      piece.level = index(level.key);
      piece.triangles.reserve(out.triangles[1].size());
      for (const auto& t : out.triangles[1]) {
        // A point the triangulation had to add is no vertex of the level:
        // its triangles are left out (valid contours never need one).
        if (std::max({t[0], t[1], t[2]}) >= input.points.size()) continue;
        if (facing_up) piece.triangles.push_back({t[0], t[1], t[2]});
        else piece.triangles.push_back({t[0], t[2], t[1]});
      }
      snapshot.caps.push_back(std::move(piece));
    };
    cap(impl_->levels.begin()->second, false);
    cap(impl_->levels.rbegin()->second, true);
  }
  return snapshot;
}

SkinReport Skin::report() const {
  SkinReport report;
  report.finished = impl_->finished;
  for (const auto& [z, level] : impl_->levels) report.levels.push_back(level.report);
  for (const auto& [z, slab] : impl_->slabs) {
    report.slabs.push_back(slab.report);
    if (slab.report.ambiguous) ++report.ambiguous_slabs;
  }
  report.implied_euler_characteristic = implied_euler_characteristic();
  return report;
}

long Skin::implied_euler_characteristic() const {
  long euler = 0;
  for (const auto& [z, slab] : impl_->slabs) euler += slab.euler_change;
  if (!impl_->levels.empty()) euler += impl_->levels.begin()->second.cap_euler + impl_->levels.rbegin()->second.cap_euler;
  return euler;
}

const SlabReport* Skin::slab_report(double lower_z) const {
  auto it = impl_->slabs.find(lower_z);
  return it == impl_->slabs.end() ? nullptr : &it->second.report;
}

const LevelReport* Skin::level_report(double z) const {
  auto it = impl_->levels.find(z);
  return it == impl_->levels.end() ? nullptr : &it->second.report;
}

const Level* Skin::level(double z) const {
  auto it = impl_->levels.find(z);
  return it == impl_->levels.end() ? nullptr : &it->second.level;
}

MeshCheck check_skin(const TriangleMesh& mesh, const SkinReport& report) {
  const bool seams = std::all_of(report.slabs.begin(), report.slabs.end(), [](const SlabReport& s) { return s.seam_faults == 0; });
  if (!seams) return check_mesh(mesh);
  MeshCheck check = check_mesh_topology(mesh);
  for (const SlabReport& slab : report.slabs) check.self_intersections += slab.crossing_pairs;
  return check;
}

Result<Reconstruction> reconstruct(const ContourSet& contours, const SkinOptions& options,
                                   std::shared_ptr<spdlog::logger> logger) {
  std::vector<const RawLevel*> order;
  for (const RawLevel& level : contours.levels) {
    if (!std::isfinite(level.z)) return make_error(ErrorCode::kNonFinite, level, "the level's z is not a finite number");
    order.push_back(&level);
  }
  std::stable_sort(order.begin(), order.end(), [](const RawLevel* a, const RawLevel* b) { return a->z < b->z; });
  for (std::size_t i = 1; i < order.size(); ++i)
    if (order[i]->z == order[i - 1]->z)
      return make_error(ErrorCode::kDuplicateLevel, *order[i],
                        "same z as the level" +
                            (order[i - 1]->source_line ? " at line " + std::to_string(order[i - 1]->source_line) : std::string()) +
                            "; levels must have distinct z");
  if (order.size() < 2) {
    Error e;
    e.code = ErrorCode::kTooFewLevels;
    e.message = "a closed skin needs at least two levels (" + std::to_string(order.size()) + " given)";
    return e;
  }
  Skin skin(options, std::move(logger));
  for (const RawLevel* level : order)
    if (Status s = skin.add_level(*level); !s) return *s.error;
  if (Status s = skin.finish(); !s) return *s.error;
  Reconstruction out;
  out.mesh = skin.mesh();
  out.report = skin.report();
  return out;
}

}  // namespace lamina::reconstruct
