#include "reconstruct/branch.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <optional>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "reconstruct/cap.hpp"
#include "reconstruct/polygon_util.hpp"
#include "reconstruct/segment_index.hpp"

namespace lamina::reconstruct {
namespace {

Point2 on_grid(const Point2& p) { return {to_float_grid(p.x), to_float_grid(p.y)}; }

// A height strictly between `low` and `high` on the float32 grid, when the
// grid has one there; else `z` as it is.
double grid_height(double z, double low, double high) {
  const double rounded = to_float_grid(z);
  return low < rounded && rounded < high ? rounded : z;
}

// Vertices of the overlay at mid-slab, one per distinct position.
class MidVertices {
 public:
  std::uint32_t at(const Point2& p) {
    auto [it, inserted] = ids_.emplace(std::make_pair(p.x, p.y), static_cast<std::uint32_t>(points_.size()));
    if (inserted) points_.push_back(p);
    return it->second;
  }
  std::vector<Point2>& points() { return points_; }

 private:
  std::map<std::pair<double, double>, std::uint32_t> ids_;
  std::vector<Point2> points_;
};

struct Insertion {
  double t;         ///< parameter along the edge, (0, 1)
  std::uint32_t id; ///< mid vertex
};

double parameter(const Point2& a, const Point2& b, const Point2& p) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double length2 = dx * dx + dy * dy;
  return length2 > 0 ? ((p.x - a.x) * dx + (p.y - a.y) * dy) / length2 : 0.0;
}

bool on_segment(const Point2& a, const Point2& b, const Point2& p) {
  return orientation(a, b, p) == 0 && std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) &&
         std::min(a.y, b.y) <= p.y && p.y <= std::max(a.y, b.y) && !(p == a) && !(p == b);
}


std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | b;
}

// Whether the triangles from `first` on are an oriented manifold around
// every own vertex: each of its edges on two triangles, once in each
// direction, and its triangles one fan (no two sheets touching at a point).
bool manifold_at_own_vertices(const SlabMesh& mesh, std::size_t first_triangle) {
  std::unordered_map<std::uint64_t, int> directed;
  std::unordered_map<VertexRef, std::vector<std::pair<VertexRef, VertexRef>>> links;
  for (std::size_t t = first_triangle; t < mesh.triangles.size(); ++t)
    for (std::size_t k = 0; k < 3; ++k) {
      const VertexRef a = mesh.triangles[t][k], b = mesh.triangles[t][(k + 1) % 3], c = mesh.triangles[t][(k + 2) % 3];
      if (++directed[(static_cast<std::uint64_t>(a) << 32) | b] > 1) return false;
      if (tag_of(a) == k_own_vertex) links[a].emplace_back(b, c);
    }
  for (const auto& [a, link] : links) {
    // The link of an interior vertex is one cycle b -> c -> ... -> b.
    std::unordered_map<VertexRef, VertexRef> next;
    for (const auto& [b, c] : link)
      if (!next.emplace(b, c).second || !directed.count((static_cast<std::uint64_t>(b) << 32) | a)) return false;
    std::size_t steps = 0;
    VertexRef v = link.front().first;
    do {
      const auto it = next.find(v);
      if (it == next.end()) return false;
      v = it->second;
    } while (++steps <= link.size() && v != link.front().first);
    if (steps != link.size()) return false;
  }
  return true;
}

/// Per contour of the group, per contour edge: the mid-slab vertices along it.
using Chains = std::vector<std::vector<std::vector<std::uint32_t>>>;

/// Pieces of A n B separated by a gap instead of gluing A's solid to B's.
struct Gap {
  std::vector<bool> separated;                   ///< per triangle of CapOutput::triangles[3]
  std::unordered_set<std::uint64_t> edges;       ///< overlay edges (mid ids) bounding a separated piece
  std::unordered_map<std::uint32_t, std::pair<VertexRef, VertexRef>> copies;  ///< mid id -> (below, above)
  std::size_t pieces = 0;
};

// The outer wall of the group that holds `p` in its material: the deepest
// one whose polygon contains it (an island in a hole of another).
long piece_at(const Level& level, const std::vector<std::size_t>& contours, const Point2& p) {
  long best = -1;
  int depth = -1;
  for (std::size_t c : contours) {
    const ForestNode& node = level.forest.nodes[c];
    if (node.kind != WallKind::kOuter || node.depth <= depth) continue;
    if (!point_in_polygon(p, level.contours[c].points)) continue;
    best = static_cast<long>(c);
    depth = node.depth;
  }
  return best;
}

// For each pair of pieces (one of A, one of B), their largest overlap stays
// glue; every other overlap piece is separated. Adds the copies of the
// separated pieces' vertices, at z_below and z_above, to `out`. Nothing to
// separate, or a vertex on two separated pieces (they touch at a point): none.
std::optional<Gap> choose_gap(const Level& lower, const std::vector<std::size_t>& lower_contours, const Level& upper,
                              const std::vector<std::size_t>& upper_contours, const CapOutput& caps,
                              const std::vector<Point2>& points, double z_below, double z_above, SlabMesh& out) {
  const auto& common = caps.triangles[3];
  std::vector<std::size_t> parent(common.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](std::size_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  std::unordered_map<std::uint64_t, std::size_t> first_use;
  for (std::size_t t = 0; t < common.size(); ++t)
    for (std::size_t k = 0; k < 3; ++k) {
      auto [it, inserted] = first_use.emplace(edge_key(common[t][k], common[t][(k + 1) % 3]), t);
      if (!inserted) parent[find(t)] = find(it->second);
    }
  struct Piece {
    double area = 0, largest = -1;
    std::size_t largest_triangle = 0;
  };
  std::map<std::size_t, Piece> pieces;  // by root
  for (std::size_t t = 0; t < common.size(); ++t) {
    const Point2 &a = points[common[t][0]], &b = points[common[t][1]], &c = points[common[t][2]];
    const double area = 0.5 * std::abs((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x));
    Piece& piece = pieces[find(t)];
    piece.area += area;
    if (area > piece.largest) piece.largest = area, piece.largest_triangle = t;
  }
  if (pieces.size() < 2) return std::nullopt;
  std::map<std::pair<long, long>, std::size_t> glue;  // pair of pieces -> root of their largest overlap
  for (const auto& [root, piece] : pieces) {
    const auto& t = common[piece.largest_triangle];
    const Point2 inside{(points[t[0]].x + points[t[1]].x + points[t[2]].x) / 3,
                        (points[t[0]].y + points[t[1]].y + points[t[2]].y) / 3};
    const std::pair<long, long> pair{piece_at(lower, lower_contours, inside), piece_at(upper, upper_contours, inside)};
    auto [it, inserted] = glue.emplace(pair, root);
    if (!inserted && piece.area > pieces[it->second].area) it->second = root;
  }
  Gap gap;
  gap.separated.resize(common.size());
  std::unordered_set<std::size_t> kept;
  for (const auto& [pair, root] : glue) kept.insert(root);
  gap.pieces = pieces.size() - kept.size();
  if (gap.pieces == 0) return std::nullopt;
  std::unordered_map<std::uint64_t, int> uses;
  std::map<std::uint32_t, std::size_t> piece_of_vertex;  // ordered: the copies are numbered alike everywhere
  for (std::size_t t = 0; t < common.size(); ++t) {
    const std::size_t root = find(t);
    if (kept.count(root)) continue;
    gap.separated[t] = true;
    for (std::size_t k = 0; k < 3; ++k) {
      ++uses[edge_key(common[t][k], common[t][(k + 1) % 3])];
      auto [it, inserted] = piece_of_vertex.emplace(common[t][k], root);
      if (!inserted && it->second != root) return std::nullopt;
    }
  }
  for (const auto& [edge, count] : uses)
    if (count == 1) gap.edges.insert(edge);
  for (const auto& [id, root] : piece_of_vertex) {
    const Point2& p = points[id];
    const auto below = k_own_vertex | static_cast<std::uint32_t>(out.vertices.size());
    out.vertices.push_back({p.x, p.y, z_below});
    const auto above = k_own_vertex | static_cast<std::uint32_t>(out.vertices.size());
    out.vertices.push_back({p.x, p.y, z_above});
    gap.copies.emplace(id, std::make_pair(below, above));
  }
  return gap;
}

// The top of a wall of A (or the bottom of one of B) at mid-slab: its chain,
// the points on a separated piece moved to their copies (A: below, B:
// above). `split` is the last point before the first segment back to
// mid-slab: the fan from the wall's first level vertex covers the points up
// to it, the fan from its second the rest; a segment that leaves mid-slab
// after it would fold the fans: nullopt.
struct WallLine {
  std::vector<VertexRef> points;
  std::size_t split = 0;
};

std::optional<WallLine> wall_line(const std::vector<std::uint32_t>& chain, const Gap* gap, bool lower_side,
                                  std::uint32_t own_base, std::unordered_set<std::uint64_t>& gap_edges_seen) {
  WallLine line;
  const std::size_t m = chain.size();
  std::vector<bool> moved(m - 1, false), copied(m, false);
  if (gap)
    for (std::size_t j = 0; j + 1 < m; ++j) {
      const std::uint64_t key = edge_key(chain[j], chain[j + 1]);
      moved[j] = gap->edges.count(key) != 0;
      if (moved[j] && !gap_edges_seen.insert(key).second) return std::nullopt;  // on two walls of one side
      if (moved[j]) copied[j] = copied[j + 1] = true;
    }
  bool split = false;
  for (std::size_t j = 0; j < m; ++j) {
    if (!copied[j]) {
      line.points.push_back(k_own_vertex | (own_base + chain[j]));
    } else {
      const auto& c = gap->copies.at(chain[j]);
      line.points.push_back(lower_side ? c.first : c.second);
    }
    if (j == 0 || copied[j] == copied[j - 1]) continue;
    if (copied[j - 1] && !split) {  // back to mid-slab: the first fan ends before
      line.split = j - 1;
      split = true;
    } else if (copied[j] && split) {
      return std::nullopt;
    }
  }
  if (!split) line.split = m - 1;
  return line;
}

struct Step {
  const std::vector<std::size_t>& lower_contours;
  const std::vector<std::uint32_t>& lower_base;
  const std::vector<std::size_t>& upper_contours;
  const std::vector<std::uint32_t>& upper_base;
  const Chains& a_chains;
  const Chains& b_chains;
  const CapOutput& caps;
  std::uint32_t own_base;
};

// Appends the walls and shelves of the step, with `gap`'s pieces separated
// when given. False when the gap cannot be built (then `out` holds a partial
// step: the caller truncates it).
bool emit_step(const Step& s, const Gap* gap, SlabMesh& out) {
  auto own = [&](std::uint32_t id) { return k_own_vertex | (s.own_base + id); };
  // Corners: ends of both a separated stretch of A's contour and of B's (a
  // crossing point). A's and B's solids would touch there at one point at
  // mid-slab: A's walls and shelf end at its lower copy, B's at its upper.
  std::unordered_set<std::uint32_t> corners;
  if (gap) {
    std::unordered_set<std::uint32_t> on_a;
    for (const auto& contour : s.a_chains)
      for (const auto& chain : contour)
        for (std::size_t j = 0; j + 1 < chain.size(); ++j)
          if (gap->edges.count(edge_key(chain[j], chain[j + 1]))) on_a.insert(chain[j]), on_a.insert(chain[j + 1]);
    for (const auto& contour : s.b_chains)
      for (const auto& chain : contour)
        for (std::size_t j = 0; j + 1 < chain.size(); ++j)
          if (gap->edges.count(edge_key(chain[j], chain[j + 1])))
            for (std::uint32_t id : {chain[j], chain[j + 1]})
              if (on_a.count(id)) corners.insert(id);
  }
  // The vertex of A's (B's) shelf at a point of mid-slab.
  auto shelf_a = [&](std::uint32_t id) { return corners.count(id) ? gap->copies.at(id).first : own(id); };
  auto shelf_b = [&](std::uint32_t id) { return corners.count(id) ? gap->copies.at(id).second : own(id); };
  std::unordered_set<std::uint64_t> seen_a, seen_b;  // separated stretches of A's contours, of B's
  // Walls of A: edge (a_e, a_e+1) of the lower level up to its chain.
  for (std::size_t k = 0; k < s.lower_contours.size(); ++k) {
    const std::size_t n = s.a_chains[k].size();
    for (std::size_t e = 0; e < n; ++e) {
      const VertexRef l0 = k_lower_vertex | (s.lower_base[s.lower_contours[k]] + static_cast<std::uint32_t>(e));
      const VertexRef l1 = k_lower_vertex | (s.lower_base[s.lower_contours[k]] + static_cast<std::uint32_t>((e + 1) % n));
      const std::optional<WallLine> top = wall_line(s.a_chains[k][e], gap, true, s.own_base, seen_a);
      if (!top) return false;
      const auto& p = top->points;
      for (std::size_t j = 0; j < top->split; ++j) out.triangles.push_back({l0, p[j + 1], p[j]});
      out.triangles.push_back({l0, l1, p[top->split]});
      for (std::size_t j = top->split; j + 1 < p.size(); ++j) out.triangles.push_back({l1, p[j + 1], p[j]});
    }
  }
  // Walls of B: its chain at mid-slab up to edge (b_e, b_e+1) of the upper level.
  for (std::size_t k = 0; k < s.upper_contours.size(); ++k) {
    const std::size_t n = s.b_chains[k].size();
    for (std::size_t e = 0; e < n; ++e) {
      const VertexRef u0 = k_upper_vertex | (s.upper_base[s.upper_contours[k]] + static_cast<std::uint32_t>(e));
      const VertexRef u1 = k_upper_vertex | (s.upper_base[s.upper_contours[k]] + static_cast<std::uint32_t>((e + 1) % n));
      const std::optional<WallLine> bottom = wall_line(s.b_chains[k][e], gap, false, s.own_base, seen_b);
      if (!bottom) return false;
      const auto& q = bottom->points;
      for (std::size_t i = 0; i < bottom->split; ++i) out.triangles.push_back({q[i], q[i + 1], u0});
      out.triangles.push_back({q[bottom->split], u1, u0});
      for (std::size_t i = bottom->split; i + 1 < q.size(); ++i) out.triangles.push_back({q[i], q[i + 1], u1});
    }
  }
  // Shelves: the overlay's faces in exactly one of A and B.
  for (const auto& t : s.caps.triangles[1]) out.triangles.push_back({shelf_a(t[0]), shelf_a(t[1]), shelf_a(t[2])});
  for (const auto& t : s.caps.triangles[2]) out.triangles.push_back({shelf_b(t[0]), shelf_b(t[2]), shelf_b(t[1])});
  if (!gap) return true;
  for (std::uint64_t edge : gap->edges)
    if (!seen_a.count(edge) && !seen_b.count(edge)) return false;  // bounded by something else
  // The gap: A's top below it, B's bottom above it, and the rims between
  // them and mid-slab, where B's (A's) material goes on beyond A's (B's)
  // wall, facing into the gap. At a corner a rim narrows to a point. Where
  // the two contours run together the gap opens to the outside: no rim.
  auto quad = [&](VertexRef a0, VertexRef a1, VertexRef b0, VertexRef b1) {  // a0-b0 below, a1-b1 above
    if (a0 != a1) out.triangles.push_back({a0, a1, b1});
    if (b0 != b1) out.triangles.push_back({a0, b1, b0});
  };
  for (const auto& contour : s.a_chains)
    for (const auto& chain : contour)
      for (std::size_t j = 0; j + 1 < chain.size(); ++j) {
        const std::uint32_t a = chain[j], b = chain[j + 1];
        if (!gap->edges.count(edge_key(a, b)) || seen_b.count(edge_key(a, b))) continue;
        quad(shelf_b(a), gap->copies.at(a).second, shelf_b(b), gap->copies.at(b).second);
      }
  for (const auto& contour : s.b_chains)
    for (const auto& chain : contour)
      for (std::size_t j = 0; j + 1 < chain.size(); ++j) {
        const std::uint32_t a = chain[j], b = chain[j + 1];
        if (!gap->edges.count(edge_key(a, b)) || seen_a.count(edge_key(a, b))) continue;
        quad(gap->copies.at(a).first, shelf_a(a), gap->copies.at(b).first, shelf_a(b));
      }
  const auto& common = s.caps.triangles[3];
  for (std::size_t t = 0; t < common.size(); ++t) {
    if (!gap->separated[t]) continue;
    const auto& c0 = gap->copies.at(common[t][0]);
    const auto& c1 = gap->copies.at(common[t][1]);
    const auto& c2 = gap->copies.at(common[t][2]);
    out.triangles.push_back({c0.first, c1.first, c2.first});     // A's top, facing up
    out.triangles.push_back({c0.second, c2.second, c1.second});  // B's bottom, facing down
  }
  return true;
}

// Counts distinct 64-bit keys: open addressing in a table reused between
// calls (a node-based set allocated once per key, which cost most of an
// Euler characteristic).
class DistinctKeys {
 public:
  void reset(std::size_t expected) {
    std::size_t size = 16;
    while (size < 2 * expected) size *= 2;
    slots_.assign(size, k_empty);
    shift_ = 64;
    for (std::size_t s = size; s > 1; s /= 2) --shift_;
    count_ = 0;
    has_empty_key_ = false;
  }
  void insert(std::uint64_t key) {
    if (key == k_empty) {
      count_ += !has_empty_key_;
      has_empty_key_ = true;
      return;
    }
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t h = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_);; h = (h + 1) & mask) {
      if (slots_[h] == key) return;
      if (slots_[h] == k_empty) {
        slots_[h] = key;
        ++count_;
        return;
      }
    }
  }
  std::size_t count() const { return count_; }

 private:
  static constexpr std::uint64_t k_empty = ~std::uint64_t{0};
  std::vector<std::uint64_t> slots_;
  unsigned shift_ = 60;
  std::size_t count_ = 0;
  bool has_empty_key_ = false;
};

}  // namespace

long euler_characteristic(const SlabMesh& mesh, std::size_t first_triangle) {
  thread_local DistinctKeys vertices, edges;
  const std::size_t corners = 3 * (mesh.triangles.size() - std::min(first_triangle, mesh.triangles.size()));
  vertices.reset(corners);
  edges.reset(corners);
  for (std::size_t t = first_triangle; t < mesh.triangles.size(); ++t)
    for (std::size_t k = 0; k < 3; ++k) {
      vertices.insert(mesh.triangles[t][k]);
      edges.insert(edge_key(mesh.triangles[t][k], mesh.triangles[t][(k + 1) % 3]));
    }
  return static_cast<long>(vertices.count()) - static_cast<long>(edges.count()) +
         static_cast<long>(mesh.triangles.size() - first_triangle);
}

BranchResult build_branch(const Level& lower, const std::vector<std::size_t>& lower_contours,
                          const std::vector<std::uint32_t>& lower_base, const Level& upper,
                          const std::vector<std::size_t>& upper_contours, const std::vector<std::uint32_t>& upper_base,
                          SlabMesh& out, const BranchOptions& options) {
  BranchResult result;
  // Mid-slab and every point made here on the float32 grid, like the levels
  // (see Skin): what the skin checks is what a PLY or STL file holds.
  const double z_mid = grid_height(0.5 * (lower.z + upper.z), lower.z, upper.z);
  MidVertices mid;
  // Segments of both sides; `contour` indexes the group's list.
  std::vector<Segment> a, b;
  auto at_mid = [](const std::vector<Point2>& points, const std::vector<Point2>& shifts, std::size_t k) {
    if (shifts.empty() || (shifts[k].x == 0 && shifts[k].y == 0)) return points;
    std::vector<Point2> moved(points);
    for (Point2& p : moved) p = on_grid({p.x + shifts[k].x, p.y + shifts[k].y});
    return moved;
  };
  for (std::size_t k = 0; k < lower_contours.size(); ++k)
    append_segments(at_mid(lower.contours[lower_contours[k]].points, options.lower_shift, k), static_cast<std::uint32_t>(k), a);
  for (std::size_t k = 0; k < upper_contours.size(); ++k)
    append_segments(at_mid(upper.contours[upper_contours[k]].points, options.upper_shift, k), static_cast<std::uint32_t>(k), b);
  const bool shifted = !options.lower_shift.empty() || !options.upper_shift.empty();
  for (const Segment& s : a) mid.at(s.a);
  for (const Segment& s : b) mid.at(s.a);
  std::vector<std::vector<Insertion>> a_insert(a.size()), b_insert(b.size());
  for (const auto& [i, j] : near_pairs(a, b, 0.0)) {
    const Segment& s = a[i];
    const Segment& t = b[j];
    const SegmentRelation relation = relate(s.a, s.b, t.a, t.b);
    if (relation == SegmentRelation::kDisjoint) continue;
    if (relation == SegmentRelation::kCross) {
      const Point2 p = on_grid(crossing_point(s.a, s.b, t.a, t.b));
      const std::uint32_t id = mid.at(p);
      a_insert[i].push_back({parameter(s.a, s.b, p), id});
      b_insert[j].push_back({parameter(t.a, t.b, p), id});
      continue;
    }
    // Touching or overlapping: an endpoint of one inside the other.
    for (const Point2& p : {t.a, t.b})
      if (on_segment(s.a, s.b, p)) a_insert[i].push_back({parameter(s.a, s.b, p), mid.at(p)});
    for (const Point2& p : {s.a, s.b})
      if (on_segment(t.a, t.b, p)) b_insert[j].push_back({parameter(t.a, t.b, p), mid.at(p)});
  }
  // Chains at mid-slab: each contour with its insertions, in order.
  auto chains = [&](const Level& level, const std::vector<std::size_t>& contours, const std::vector<Segment>& segments,
                    std::vector<std::vector<Insertion>>& inserts) {
    std::vector<std::vector<std::vector<std::uint32_t>>> per_contour(contours.size());
    std::size_t s = 0;
    for (std::size_t k = 0; k < contours.size(); ++k) {
      const std::size_t n = level.contours[contours[k]].points.size();
      per_contour[k].resize(n);
      for (std::size_t e = 0; e < n; ++e, ++s) {
        auto& list = inserts[s];
        std::sort(list.begin(), list.end(), [](const Insertion& x, const Insertion& y) { return x.t < y.t; });
        auto& chain = per_contour[k][e];
        chain.push_back(mid.at(segments[s].a));
        for (const Insertion& ins : list)
          if (chain.back() != ins.id) chain.push_back(ins.id);
        const std::uint32_t end = mid.at(segments[s].b);
        if (chain.back() == end) chain.pop_back();
        chain.push_back(end);
      }
    }
    return per_contour;
  };
  const auto a_chains = chains(lower, lower_contours, a, a_insert);
  const auto b_chains = chains(upper, upper_contours, b, b_insert);

  // Shelves: the overlay's faces in exactly one of A and B.
  CapInput input;
  input.points = mid.points();
  for (const auto& contour : a_chains) {
    CapLoop loop;
    loop.in_a = true, loop.in_b = false;
    for (const auto& chain : contour) loop.ids.insert(loop.ids.end(), chain.begin(), chain.end() - 1);
    input.loops.push_back(std::move(loop));
  }
  for (const auto& contour : b_chains) {
    CapLoop loop;
    loop.in_a = false, loop.in_b = true;
    for (const auto& chain : contour) loop.ids.insert(loop.ids.end(), chain.begin(), chain.end() - 1);
    input.loops.push_back(std::move(loop));
  }
  const CapOutput caps = triangulate_regions(input);
  result.lower_only_area = caps.area[1];
  result.upper_only_area = caps.area[2];
  result.common_area = caps.area[3];
  result.added_vertices = caps.added_vertices;
  // Where the triangulation split a loop edge (chains that cross once
  // their crossing points are rounded, walls that nearly coincide), the
  // points go into the chains too: walls and shelves share every edge.
  for (const Point2& p : caps.added_points) mid.points().push_back(on_grid(p));
  auto refine = [&](Chains& chains, std::size_t first_loop) {
    for (std::size_t k = 0; k < chains.size(); ++k) {
      const auto& inserted = caps.inserted[first_loop + k];
      std::size_t edge = 0;  // loop edge index: chain j's edges follow each other
      for (auto& chain : chains[k]) {
        std::vector<std::uint32_t> refined{chain.front()};
        for (std::size_t j = 0; j + 1 < chain.size(); ++j, ++edge) {
          for (std::uint32_t id : inserted[edge]) refined.push_back(id);
          refined.push_back(chain[j + 1]);
        }
        chain = std::move(refined);
      }
    }
  };
  Chains a_refined = a_chains, b_refined = b_chains;
  if (caps.added_vertices > 0 || std::any_of(caps.inserted.begin(), caps.inserted.end(), [](const auto& loop) {
        return std::any_of(loop.begin(), loop.end(), [](const auto& edge) { return !edge.empty(); });
      })) {
    refine(a_refined, 0);
    refine(b_refined, a_chains.size());
  }

  const std::size_t first_triangle = out.triangles.size();
  const std::uint32_t own_base = static_cast<std::uint32_t>(out.vertices.size());
  for (const Point2& p : mid.points()) out.vertices.push_back({p.x, p.y, z_mid});
  const Step step{lower_contours, lower_base, upper_contours, upper_base, a_refined, b_refined, caps, own_base};
  emit_step(step, nullptr, out);
  if (!options.euler || euler_characteristic(out, first_triangle) == *options.euler || caps.added_vertices > 0 || shifted)
    return result;
  const double gap = options.gap_fraction * (upper.z - lower.z);
  const double z_below = grid_height(z_mid - 0.5 * gap, lower.z, z_mid), z_above = grid_height(z_mid + 0.5 * gap, z_mid, upper.z);
  std::optional<Gap> separation = choose_gap(lower, lower_contours, upper, upper_contours, caps, mid.points(),
                                             z_below, z_above, out);
  if (!separation) return result;
  out.triangles.resize(first_triangle);
  if (emit_step(step, &*separation, out) && euler_characteristic(out, first_triangle) == *options.euler &&
      manifold_at_own_vertices(out, first_triangle)) {
    result.separated_overlaps = separation->pieces;
    return result;
  }
  out.triangles.resize(first_triangle);
  out.vertices.resize(own_base + mid.points().size());
  emit_step(step, nullptr, out);
  return result;
}

}  // namespace lamina::reconstruct
