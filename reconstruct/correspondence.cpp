#include "reconstruct/correspondence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numeric>
#include <unordered_set>

#include "reconstruct/containment.hpp"
#include "reconstruct/likeness.hpp"
#include "reconstruct/polygon_util.hpp"
#include "reconstruct/segment_index.hpp"

namespace lamina::reconstruct {

std::vector<Piece> pieces_of(const Level& level) {
  std::vector<Piece> pieces;
  for (const ForestNode& node : level.forest.nodes) {
    if (node.kind != WallKind::kOuter) continue;
    Piece piece;
    piece.outer = node.contour;
    for (std::size_t child : node.children) piece.holes.push_back(level.forest.nodes[child].contour);
    pieces.push_back(std::move(piece));
  }
  return pieces;
}

namespace {

std::uint64_t key(std::size_t lower, std::size_t upper) {
  return (static_cast<std::uint64_t>(lower) << 32) | static_cast<std::uint64_t>(upper);
}

struct UnionFind {
  std::vector<std::size_t> parent;
  explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  std::size_t find(std::size_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void join(std::size_t a, std::size_t b) { parent[find(a)] = find(b); }
};

std::vector<const std::vector<Point2>*> loops_of(const Level& level) {
  std::vector<const std::vector<Point2>*> loops;
  for (const Contour& c : level.contours) loops.push_back(&c.points);
  return loops;
}

// Relations between the contours of two levels, computed once per slab:
// which boundaries meet (a segment grid), and which contours of one level
// hold the first point of each contour of the other (one strip structure
// per level). Linear in the points of both levels, whatever the number of
// contours: no test runs per pair of contours.
class ContourRelations {
 public:
  ContourRelations(const Level& lower, const Level& upper)
      : lower_loops_(loops_of(lower)), upper_loops_(loops_of(upper)) {
    std::vector<Segment> a, b;
    for (std::size_t c = 0; c < lower.contours.size(); ++c) append_segments(lower.contours[c].points, static_cast<std::uint32_t>(c), a);
    for (std::size_t c = 0; c < upper.contours.size(); ++c) append_segments(upper.contours[c].points, static_cast<std::uint32_t>(c), b);
    for (const auto& [i, j] : near_pairs(a, b, 0.0)) {
      const std::uint64_t k = key(a[i].contour, b[j].contour);
      if (crossing_.count(k)) continue;
      if (relate(a[i].a, a[i].b, b[j].a, b[j].b) != SegmentRelation::kDisjoint) {
        crossing_.insert(k);
        crossings_.emplace_back(a[i].contour, b[j].contour);
      }
    }
    std::sort(crossings_.begin(), crossings_.end());
    for (const Contour& c : lower.contours) {
      lower_boxes_.push_back(bounding_box(c.points));
      lower_in_upper_.push_back(upper_loops_.containers(c.points[0]));
    }
    for (const Contour& c : upper.contours) {
      upper_boxes_.push_back(bounding_box(c.points));
      upper_in_lower_.push_back(lower_loops_.containers(c.points[0]));
    }
  }

  /// Boundaries of lower contour l and upper contour u meet.
  bool cross(std::size_t l, std::size_t u) const { return crossing_.count(key(l, u)) != 0; }
  /// Every pair (l, u) whose boundaries meet, increasing.
  const std::vector<std::pair<std::size_t, std::size_t>>& crossings() const { return crossings_; }

  /// Upper contour u lies inside lower contour l (boundaries disjoint).
  bool upper_inside_lower(std::size_t u, std::size_t l) const {
    if (cross(l, u) || !lower_boxes_[l].contains(upper_boxes_[u])) return false;
    return std::binary_search(upper_in_lower_[u].begin(), upper_in_lower_[u].end(), static_cast<std::uint32_t>(l));
  }
  bool lower_inside_upper(std::size_t l, std::size_t u) const {
    if (cross(l, u) || !upper_boxes_[u].contains(lower_boxes_[l])) return false;
    return std::binary_search(lower_in_upper_[l].begin(), lower_in_upper_[l].end(), static_cast<std::uint32_t>(u));
  }
  /// The lower contours holding upper contour u's first point (and the reverse).
  const std::vector<std::uint32_t>& lower_containers_of(std::size_t u) const { return upper_in_lower_[u]; }
  const std::vector<std::uint32_t>& upper_containers_of(std::size_t l) const { return lower_in_upper_[l]; }
  const LoopContainment& loops(bool lower) const { return lower ? lower_loops_ : upper_loops_; }
  const BoundingBox& lower_box(std::size_t l) const { return lower_boxes_[l]; }
  const BoundingBox& upper_box(std::size_t u) const { return upper_boxes_[u]; }

 private:
  LoopContainment lower_loops_, upper_loops_;
  std::unordered_set<std::uint64_t> crossing_;
  std::vector<std::pair<std::size_t, std::size_t>> crossings_;
  std::vector<std::vector<std::uint32_t>> lower_in_upper_, upper_in_lower_;
  std::vector<BoundingBox> lower_boxes_, upper_boxes_;
};

std::vector<std::size_t> contours_of(const Piece& p) {
  std::vector<std::size_t> c{p.outer};
  c.insert(c.end(), p.holes.begin(), p.holes.end());
  return c;
}

// The piece each contour of a level bounds (as its outer wall or a hole).
std::vector<std::size_t> piece_of_contour(const Level& level, const std::vector<Piece>& pieces) {
  std::vector<std::size_t> of(level.contours.size(), 0);
  for (std::size_t i = 0; i < pieces.size(); ++i)
    for (std::size_t c : contours_of(pieces[i])) of[c] = i;
  return of;
}

// Whether contour `c` (first point) lies in the material of piece `p` of
// the other level, given the containers of that point there and no
// boundary of `p` meeting it: inside p's outer wall, in none of its holes.
bool in_material(const std::vector<std::uint32_t>& containers, const Piece& p) {
  bool in_outer = false, in_hole = false;
  for (std::uint32_t k : containers) {
    if (k == p.outer) in_outer = true;
    else if (std::find(p.holes.begin(), p.holes.end(), k) != p.holes.end()) in_hole = true;
  }
  return in_outer && !in_hole;
}

// Positive-area overlap of the material of lower piece p and upper piece q,
// their boundaries not meeting (the caller checks crossings first).
// Connected open regions whose boundaries are disjoint overlap iff a
// boundary curve of one lies inside the other.
bool pieces_overlap_inside(const Piece& p, const Piece& q, const ContourRelations& rel) {
  for (std::size_t u : contours_of(q))
    if (rel.lower_box(p.outer).contains(rel.upper_box(u)) && in_material(rel.lower_containers_of(u), p)) return true;
  for (std::size_t l : contours_of(p))
    if (rel.upper_box(q.outer).contains(rel.lower_box(l)) && in_material(rel.upper_containers_of(l), q)) return true;
  return false;
}

// Voids of two holes overlap (islands ignored).
bool holes_overlap(std::size_t l, std::size_t u, const ContourRelations& rel) {
  return rel.cross(l, u) || rel.upper_inside_lower(u, l) || rel.lower_inside_upper(l, u);
}

Region region_of(const Level& level, const Piece& piece) {
  Region r;
  r.outer = level.contours[piece.outer].points;
  for (std::size_t h : piece.holes) r.holes.push_back(level.contours[h].points);
  return r;
}

double piece_area(const Level& level, const Piece& piece) {
  double area = level.forest.nodes[piece.outer].area;
  for (std::size_t h : piece.holes) area -= level.forest.nodes[h].area;
  return area;
}

// The closest points of two disjoint segments (a0 a1) and (b0 b1).
std::pair<Point2, Point2> closest_points(const Point2& a0, const Point2& a1, const Point2& b0, const Point2& b1) {
  auto project = [](const Point2& p, const Point2& s0, const Point2& s1) {
    const double dx = s1.x - s0.x, dy = s1.y - s0.y, length2 = dx * dx + dy * dy;
    const double t = length2 > 0 ? std::clamp(((p.x - s0.x) * dx + (p.y - s0.y) * dy) / length2, 0.0, 1.0) : 0.0;
    return Point2{s0.x + t * dx, s0.y + t * dy};
  };
  std::pair<Point2, Point2> best{a0, project(a0, b0, b1)};
  double best_d = std::hypot(best.first.x - best.second.x, best.first.y - best.second.y);
  auto consider = [&](const Point2& on_a, const Point2& on_b) {
    const double d = std::hypot(on_a.x - on_b.x, on_a.y - on_b.y);
    if (d < best_d) best_d = d, best = {on_a, on_b};
  };
  consider(a1, project(a1, b0, b1));
  consider(project(b0, a0, a1), b0);
  consider(project(b1, a0, a1), b1);
  return best;
}

// Extent of a contour along the unit direction (ux, uy).
double extent_along(const std::vector<Point2>& points, double ux, double uy) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Point2& p : points) {
    const double t = p.x * ux + p.y * uy;
    lo = std::min(lo, t), hi = std::max(hi, t);
  }
  return hi - lo;
}

// The least extent of a contour over 16 directions (within 2 % of its true
// least width, from above).
double least_width(const std::vector<Point2>& points) {
  double least = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 16; ++k) {
    const double a = k * 3.14159265358979323846 / 16;
    least = std::min(least, extent_along(points, std::cos(a), std::sin(a)));
  }
  return least;
}

// The nearest piece of the other level for a piece alone.
struct Nearest {
  std::size_t to = 0;
  double gap = std::numeric_limits<double>::infinity();
  Point2 from_point, to_point;  ///< closest points: on the piece, on `to`
};

// For each piece of `side` marked in `alone`: its nearest piece of `other`
// within `reach_mm` (closest points of their boundaries). A segment grid
// over the alone pieces' boundaries and the other level's: linear in the
// points for pieces that are small against the reach.
std::vector<Nearest> nearest_pieces(const Level& side, const std::vector<Piece>& side_pieces, const std::vector<bool>& alone,
                                    const Level& other, const std::vector<std::size_t>& other_piece_of, double reach_mm) {
  std::vector<Nearest> nearest(side_pieces.size());
  std::vector<Segment> mine, theirs;
  std::vector<std::size_t> piece_of_segment_contour;  // contour -> piece, for mine
  for (std::size_t i = 0; i < side_pieces.size(); ++i) {
    if (!alone[i]) continue;
    for (std::size_t c : contours_of(side_pieces[i])) append_segments(side.contours[c].points, static_cast<std::uint32_t>(i), mine);
  }
  if (mine.empty()) return nearest;
  for (std::size_t c = 0; c < other.contours.size(); ++c) append_segments(other.contours[c].points, static_cast<std::uint32_t>(c), theirs);
  for (const auto& [i, j] : near_pairs(mine, theirs, 0.5 * reach_mm)) {
    const Segment& s = mine[i];
    const Segment& t = theirs[j];
    const auto [p, q] = closest_points(s.a, s.b, t.a, t.b);
    const double d = std::hypot(p.x - q.x, p.y - q.y);
    Nearest& n = nearest[s.contour];  // contour holds the piece index here
    if (d < n.gap) n = {other_piece_of[t.contour], d, p, q};
  }
  return nearest;
}

std::vector<Point2> shifted(const std::vector<Point2>& points, const Point2& by) {
  std::vector<Point2> out(points);
  for (Point2& p : out) p.x += by.x, p.y += by.y;
  return out;
}

// Whether piece `p` of `side`, moved by `shift`, is a valid join to piece
// `q` of `other` at mid-slab: its outer wall crosses q's (the two overlap),
// it meets no other contour of either level, holds none, and lies inside
// the same contours of its level as before and inside no contour of the
// other level but q and those holding q.
bool valid_shift(const Level& side, const Piece& p, const LoopContainment& side_loops, const Level& other, const Piece& q,
                 const LoopContainment& other_loops, const Point2& shift) {
  const std::vector<Point2> moved = shifted(side.contours[p.outer].points, shift);
  const BoundingBox box = bounding_box(moved);
  std::vector<Segment> a, b;
  append_segments(moved, 0, a);
  for (std::size_t c = 0; c < side.contours.size(); ++c)
    if (c != p.outer && bounding_box(side.contours[c].points).overlaps(box)) append_segments(side.contours[c].points, static_cast<std::uint32_t>(2 * c), b);
  for (std::size_t c = 0; c < other.contours.size(); ++c)
    if (bounding_box(other.contours[c].points).overlaps(box)) append_segments(other.contours[c].points, static_cast<std::uint32_t>(2 * c + 1), b);
  bool crosses_q = false;
  for (const auto& [i, j] : near_pairs(a, b, 0.0)) {
    const SegmentRelation r = relate(a[i].a, a[i].b, b[j].a, b[j].b);
    if (r == SegmentRelation::kDisjoint) continue;
    const bool on_other = b[j].contour % 2 == 1;
    const std::size_t c = b[j].contour / 2;
    if (!on_other || c != q.outer || r != SegmentRelation::kCross) return false;  // touching q, or anything else
    crosses_q = true;
  }
  if (!crosses_q) return false;
  // No contour inside the moved one (their boundaries do not meet it).
  for (const Level* level : {&side, &other})
    for (std::size_t c = 0; c < level->contours.size(); ++c) {
      if (level == &side && c == p.outer) continue;
      if (level == &other && c == q.outer) continue;
      const auto& points = level->contours[c].points;
      if (box.contains(bounding_box(points)) && point_in_polygon(points[0], moved)) return false;
    }
  if (side_loops.containers(moved[0]) != side_loops.containers(side.contours[p.outer].points[0])) {
    // Moving a piece out of (or into) a hole of its own level: not allowed.
    // (containers() of the unmoved point includes p itself only when its
    // first point lies inside itself, which a point of the boundary may.)
    std::vector<std::uint32_t> before = side_loops.containers(side.contours[p.outer].points[0]);
    std::vector<std::uint32_t> after = side_loops.containers(moved[0]);
    auto drop_self = [&](std::vector<std::uint32_t>& v) { v.erase(std::remove(v.begin(), v.end(), static_cast<std::uint32_t>(p.outer)), v.end()); };
    drop_self(before), drop_self(after);
    if (before != after) return false;
  }
  std::vector<std::uint32_t> around_q = other_loops.containers(other.contours[q.outer].points[0]);
  around_q.erase(std::remove(around_q.begin(), around_q.end(), static_cast<std::uint32_t>(q.outer)), around_q.end());
  std::vector<std::uint32_t> around_moved = other_loops.containers(moved[0]);
  around_moved.erase(std::remove(around_moved.begin(), around_moved.end(), static_cast<std::uint32_t>(q.outer)), around_moved.end());
  return around_q == around_moved;
}

}  // namespace

Correspondence correspond(const Level& lower, const Level& upper, const CorrespondenceOptions& options) {
  Correspondence out;
  out.lower = pieces_of(lower);
  out.upper = pieces_of(upper);
  const std::size_t nl = out.lower.size(), nu = out.upper.size();
  const ContourRelations rel(lower, upper);
  const std::vector<std::size_t> lower_piece = piece_of_contour(lower, out.lower);
  const std::vector<std::size_t> upper_piece = piece_of_contour(upper, out.upper);
  UnionFind sets(nl + nu);
  // Overlapping pieces: those whose boundaries meet, and those with a
  // boundary inside the other (candidates from the containers of first points).
  std::vector<std::pair<std::size_t, std::size_t>> crossing_pieces, candidates;
  for (const auto& [l, u] : rel.crossings()) crossing_pieces.emplace_back(lower_piece[l], upper_piece[u]);
  std::sort(crossing_pieces.begin(), crossing_pieces.end());
  crossing_pieces.erase(std::unique(crossing_pieces.begin(), crossing_pieces.end()), crossing_pieces.end());
  for (std::size_t u = 0; u < upper.contours.size(); ++u)
    for (std::uint32_t l : rel.lower_containers_of(u)) candidates.emplace_back(lower_piece[l], upper_piece[u]);
  for (std::size_t l = 0; l < lower.contours.size(); ++l)
    for (std::uint32_t u : rel.upper_containers_of(l)) candidates.emplace_back(lower_piece[l], upper_piece[u]);
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  std::vector<std::pair<std::size_t, std::size_t>> overlapping = crossing_pieces;
  for (const auto& [i, j] : candidates)
    if (!std::binary_search(crossing_pieces.begin(), crossing_pieces.end(), std::pair{i, j}) &&
        pieces_overlap_inside(out.lower[i], out.upper[j], rel))
      overlapping.emplace_back(i, j);
  std::sort(overlapping.begin(), overlapping.end());
  std::vector<std::size_t> degree(nl + nu, 0);
  for (const auto& [i, j] : overlapping) {
    sets.join(i, nl + j);
    ++degree[i], ++degree[nl + j];
  }
  // Lonely pieces on both sides: pair by shape likeness once centroids are
  // aligned (a big sideways shift), best first. Each tries the few lonely
  // pieces of the other level with the nearest centroids (and an area that
  // allows the IoU needed), so the cost stays linear in their number.
  std::vector<bool> by_shape(nl + nu, false);
  {
    std::vector<std::size_t> lonely_lower, lonely_upper;
    for (std::size_t i = 0; i < nl; ++i) if (degree[i] == 0) lonely_lower.push_back(i);
    for (std::size_t j = 0; j < nu; ++j) if (degree[nl + j] == 0) lonely_upper.push_back(j);
    std::vector<RegionMeasures> upper_measures(nu);
    for (std::size_t j : lonely_upper) upper_measures[j] = measure(region_of(upper, out.upper[j]));
    // Lonely upper pieces by centroid x, for the nearest ones.
    std::vector<std::size_t> by_x = lonely_upper;
    std::sort(by_x.begin(), by_x.end(), [&](std::size_t a, std::size_t b) { return upper_measures[a].centroid.x < upper_measures[b].centroid.x; });
    struct Candidate { double iou; std::size_t i, j; };
    std::vector<Candidate> shape_candidates;
    for (std::size_t i : lonely_lower) {
      const Region region = region_of(lower, out.lower[i]);
      const RegionMeasures m = measure(region);
      // The nearest `shape_candidates` centroids: walk outwards in x from
      // the query until the x distance alone exceeds the k-th best.
      std::vector<std::pair<double, std::size_t>> best;  // (distance, j)
      const std::size_t k = std::max<std::size_t>(options.shape_candidates, 1);
      auto consider = [&](std::size_t j) {
        const RegionMeasures& n = upper_measures[j];
        if (out.lower[i].holes.size() != out.upper[j].holes.size()) return;
        if (std::min(m.area, n.area) < options.min_shape_iou * std::max(m.area, n.area)) return;  // IoU <= min/max
        best.emplace_back(std::hypot(m.centroid.x - n.centroid.x, m.centroid.y - n.centroid.y), j);
        std::sort(best.begin(), best.end());
        if (best.size() > k) best.pop_back();
      };
      const auto start = std::lower_bound(by_x.begin(), by_x.end(), m.centroid.x,
                                          [&](std::size_t j, double x) { return upper_measures[j].centroid.x < x; }) - by_x.begin();
      for (std::ptrdiff_t left = start - 1, right = start; left >= 0 || right < static_cast<std::ptrdiff_t>(by_x.size());) {
        const double dl = left >= 0 ? m.centroid.x - upper_measures[by_x[static_cast<std::size_t>(left)]].centroid.x : INFINITY;
        const double dr = right < static_cast<std::ptrdiff_t>(by_x.size()) ? upper_measures[by_x[static_cast<std::size_t>(right)]].centroid.x - m.centroid.x : INFINITY;
        if (best.size() == k && std::min(dl, dr) > best.back().first) break;
        if (dl <= dr) consider(by_x[static_cast<std::size_t>(left--)]);
        else consider(by_x[static_cast<std::size_t>(right++)]);
      }
      for (const auto& [distance, j] : best) {
        const Likeness like = aligned_likeness({region}, {region_of(upper, out.upper[j])});
        if (like.iou >= options.min_shape_iou) shape_candidates.push_back({like.iou, i, j});
      }
    }
    std::stable_sort(shape_candidates.begin(), shape_candidates.end(), [](const Candidate& a, const Candidate& b) { return a.iou > b.iou; });
    for (const Candidate& c : shape_candidates) {
      if (degree[c.i] != 0 || degree[nl + c.j] != 0) continue;
      sets.join(c.i, nl + c.j);
      degree[c.i] = degree[nl + c.j] = 1;
      by_shape[c.i] = by_shape[nl + c.j] = true;
    }
  }
  // Joins of the pieces still alone (see the header).
  std::vector<Join> joins;
  const double spacing = upper.z - lower.z;
  const double reach = options.join_reach_spacings * spacing;
  if (reach > 0) {
    auto excluded = [&](bool is_lower, std::size_t piece) {
      return std::find(options.no_join.begin(), options.no_join.end(), std::pair{is_lower, piece}) != options.no_join.end();
    };
    std::vector<bool> alone_lower(nl), alone_upper(nu);
    for (std::size_t i = 0; i < nl; ++i) alone_lower[i] = degree[i] == 0;
    for (std::size_t j = 0; j < nu; ++j) alone_upper[j] = degree[nl + j] == 0;
    // Nearest pieces out to two reaches: the joins, and the near misses.
    const std::vector<Nearest> from_lower = nearest_pieces(lower, out.lower, alone_lower, upper, upper_piece, 2 * reach);
    const std::vector<Nearest> from_upper = nearest_pieces(upper, out.upper, alone_upper, lower, lower_piece, 2 * reach);
    struct Edge {
      double gap;
      bool lower;
      std::size_t piece, to;
      Point2 from_point, to_point;
    };
    std::vector<Edge> edges;
    for (bool is_lower : {true, false}) {
      const auto& nearest = is_lower ? from_lower : from_upper;
      const Level& side = is_lower ? lower : upper;
      const Level& other = is_lower ? upper : lower;
      const auto& side_pieces = is_lower ? out.lower : out.upper;
      const auto& other_pieces = is_lower ? out.upper : out.lower;
      for (std::size_t i = 0; i < nearest.size(); ++i) {
        const Nearest& n = nearest[i];
        if (!(n.gap <= 2 * reach) || excluded(is_lower, i)) continue;
        // Thin: the smaller of the two is narrow (its least width).
        const bool mine_smaller = piece_area(side, side_pieces[i]) <= piece_area(other, other_pieces[n.to]);
        const auto& smaller = mine_smaller ? side.contours[side_pieces[i].outer].points : other.contours[other_pieces[n.to].outer].points;
        const bool thin = n.gap > 0 && least_width(smaller) <= options.join_width_spacings * spacing;
        if (n.gap <= reach && thin) edges.push_back({n.gap, is_lower, i, n.to, n.from_point, n.to_point});
        else out.near_misses.push_back({is_lower, i, n.to, n.gap, thin, n.from_point});
      }
    }
    std::stable_sort(edges.begin(), edges.end(), [](const Edge& a, const Edge& b) { return a.gap < b.gap; });
    // Accept by increasing gap: a piece joins once, and never one that joins
    // elsewhere itself (its shift would move it away from the joiner).
    auto index = [&](bool is_lower, std::size_t piece) { return is_lower ? piece : nl + piece; };
    std::vector<char> attached(nl + nu, 0), joiner(nl + nu, 0), targeted(nl + nu, 0);
    for (std::size_t k = 0; k < nl + nu; ++k) attached[k] = degree[k] != 0;
    std::vector<Edge> accepted;
    for (const Edge& e : edges) {
      const std::size_t from = index(e.lower, e.piece), to = index(!e.lower, e.to);
      if (attached[from]) continue;
      if (joiner[to]) {
        out.near_misses.push_back({e.lower, e.piece, e.to, e.gap, true, e.from_point});
        continue;
      }
      attached[from] = attached[to] = 1;
      joiner[from] = 1;
      ++targeted[to];
      accepted.push_back(e);
    }
    // A tube where both were alone, nothing else joins either, and their
    // holes pair up (none, or one each); otherwise the joiner is shifted
    // into the other at mid-slab, when that is valid (else no join).
    for (const Edge& e : accepted) {
      const std::size_t from = index(e.lower, e.piece), to = index(!e.lower, e.to);
      const Piece& p = e.lower ? out.lower[e.piece] : out.upper[e.piece];
      const Piece& q = e.lower ? out.upper[e.to] : out.lower[e.to];
      Join join{e.lower, e.piece, e.to, e.gap, {0, 0}};
      const bool tube = degree[to] == 0 && targeted[to] == 1 && targeted[from] == 0 && p.holes.size() == q.holes.size() &&
                        p.holes.size() <= 1;
      if (!tube) {
        if (!p.holes.empty()) continue;
        const Level& side = e.lower ? lower : upper;
        const Level& other = e.lower ? upper : lower;
        const double ux = (e.to_point.x - e.from_point.x) / e.gap, uy = (e.to_point.y - e.from_point.y) / e.gap;
        // Into q by a fraction of the smaller of p's extent along the gap,
        // q's size and the spacing; shallower if that is not valid.
        double depth = 0.5 * std::min({extent_along(side.contours[p.outer].points, ux, uy),
                                       std::sqrt(std::max(piece_area(other, q), 0.0)), spacing});
        bool valid = false;
        for (int attempt = 0; attempt < 3 && !valid; ++attempt, depth *= 0.25) {
          join.shift = {e.to_point.x - e.from_point.x + depth * ux, e.to_point.y - e.from_point.y + depth * uy};
          valid = valid_shift(side, p, rel.loops(e.lower), other, q, rel.loops(!e.lower), join.shift);
        }
        if (!valid) {
          out.near_misses.push_back({e.lower, e.piece, e.to, e.gap, true, e.from_point});
          continue;
        }
      }
      sets.join(from, to);
      ++degree[from], ++degree[to];
      joins.push_back(join);
    }
  }
  // A near miss that something else joined is no miss.
  out.near_misses.erase(std::remove_if(out.near_misses.begin(), out.near_misses.end(),
                                       [&](const NearMiss& m) { return degree[m.lower ? m.piece : nl + m.piece] != 0; }),
                        out.near_misses.end());
  // Groups in a deterministic order: by their smallest member.
  std::map<std::size_t, std::size_t> group_of_root;
  for (std::size_t k = 0; k < nl + nu; ++k) {
    const std::size_t root = sets.find(k);
    auto [it, inserted] = group_of_root.emplace(root, out.groups.size());
    if (inserted) out.groups.emplace_back();
    Group& g = out.groups[it->second];
    if (k < nl) g.lower_pieces.push_back(k); else g.upper_pieces.push_back(k - nl);
    g.by_shape = g.by_shape || by_shape[k];
  }
  for (const Join& j : joins)
    out.groups[group_of_root.at(sets.find(j.lower ? j.piece : nl + j.piece))].joins.push_back(j);
  for (Group& g : out.groups) {
    for (std::size_t i : g.lower_pieces) for (std::size_t c : contours_of(out.lower[i])) g.lower_contours.push_back(c);
    for (std::size_t j : g.upper_pieces) for (std::size_t c : contours_of(out.upper[j])) g.upper_contours.push_back(c);
    const bool shifted_join = std::any_of(g.joins.begin(), g.joins.end(), [](const Join& j) { return j.shift.x != 0 || j.shift.y != 0; });
    const bool tube_join = !g.joins.empty() && !shifted_join;
    if (shifted_join) {
      g.lower_shift.assign(g.lower_contours.size(), Point2{0, 0});
      g.upper_shift.assign(g.upper_contours.size(), Point2{0, 0});
      for (const Join& j : g.joins) {
        const std::size_t outer = j.lower ? out.lower[j.piece].outer : out.upper[j.piece].outer;
        auto& contours = j.lower ? g.lower_contours : g.upper_contours;
        auto& shifts = j.lower ? g.lower_shift : g.upper_shift;
        for (std::size_t k = 0; k < contours.size(); ++k)
          if (contours[k] == outer) shifts[k] = j.shift;
      }
    }
    GroupShape shape;
    shape.lower_pieces = g.lower_pieces.size();
    shape.upper_pieces = g.upper_pieces.size();
    // Holes of the group, matched by void overlap: candidates are the pairs
    // whose boundaries meet and those where one holds the other's first point.
    std::vector<std::size_t> lower_holes, upper_holes;
    for (std::size_t i : g.lower_pieces) for (std::size_t h : out.lower[i].holes) lower_holes.push_back(h);
    for (std::size_t j : g.upper_pieces) for (std::size_t h : out.upper[j].holes) upper_holes.push_back(h);
    std::vector<std::size_t> lower_degree(lower_holes.size(), 0), upper_degree(upper_holes.size(), 0);
    std::vector<std::pair<std::size_t, std::size_t>> hole_pairs;  // (index into lower_holes, into upper_holes)
    if (g.by_shape || tube_join) {
      if (lower_holes.size() == 1 && upper_holes.size() == 1) hole_pairs.emplace_back(0, 0);
    } else if (!lower_holes.empty() && !upper_holes.empty()) {
      std::map<std::size_t, std::size_t> lower_at, upper_at;  // contour -> index in the lists
      for (std::size_t a = 0; a < lower_holes.size(); ++a) lower_at[lower_holes[a]] = a;
      for (std::size_t b = 0; b < upper_holes.size(); ++b) upper_at[upper_holes[b]] = b;
      std::vector<std::pair<std::size_t, std::size_t>> maybe;
      for (const auto& [l, u] : rel.crossings())
        if (lower_at.count(l) && upper_at.count(u)) maybe.emplace_back(lower_at[l], upper_at[u]);
      for (std::size_t b = 0; b < upper_holes.size(); ++b)
        for (std::uint32_t l : rel.lower_containers_of(upper_holes[b]))
          if (lower_at.count(l)) maybe.emplace_back(lower_at[l], b);
      for (std::size_t a = 0; a < lower_holes.size(); ++a)
        for (std::uint32_t u : rel.upper_containers_of(lower_holes[a]))
          if (upper_at.count(u)) maybe.emplace_back(a, upper_at[u]);
      std::sort(maybe.begin(), maybe.end());
      maybe.erase(std::unique(maybe.begin(), maybe.end()), maybe.end());
      for (const auto& [a, b] : maybe)
        if (holes_overlap(lower_holes[a], upper_holes[b], rel)) hole_pairs.emplace_back(a, b);
    }
    for (const auto& [a, b] : hole_pairs) ++lower_degree[a], ++upper_degree[b];
    for (std::size_t d : lower_degree) {
      if (d > 1) shape.holes_one_to_one = false;
      if (d == 0) ++shape.lower_unmatched_holes;
    }
    for (std::size_t d : upper_degree) {
      if (d > 1) shape.holes_one_to_one = false;
      if (d == 0) ++shape.upper_unmatched_holes;
    }
    shape.matched_holes = hole_pairs.size();
    if (shape.lower_pieces == 1 && shape.upper_pieces == 1 && shape.lower_unmatched_holes + shape.upper_unmatched_holes == 1) {
      // Is the lonely hole over the other level's material (a cup's floor)
      // or open to the outside through a concave wall (croissant-donut)?
      const Piece& p = out.lower[g.lower_pieces[0]];
      const Piece& q = out.upper[g.upper_pieces[0]];
      bool covered = true;
      if (shape.upper_unmatched_holes == 1) {
        std::size_t h = 0;
        for (std::size_t b = 0; b < upper_holes.size(); ++b) if (upper_degree[b] == 0) h = upper_holes[b];
        for (std::size_t l : contours_of(p)) covered = covered && !rel.cross(l, h) && !rel.lower_inside_upper(l, h);
        covered = covered && rel.upper_inside_lower(h, p.outer);
      } else {
        std::size_t h = 0;
        for (std::size_t a = 0; a < lower_holes.size(); ++a) if (lower_degree[a] == 0) h = lower_holes[a];
        for (std::size_t u : contours_of(q)) covered = covered && !rel.cross(h, u) && !rel.upper_inside_lower(u, h);
        covered = covered && rel.lower_inside_upper(h, q.outer);
      }
      shape.unmatched_hole_covered = covered;
    }
    g.kind = classify(shape);
    if (g.kind == TransitionKind::kTube) {
      g.tubes.emplace_back(out.lower[g.lower_pieces[0]].outer, out.upper[g.upper_pieces[0]].outer);
      for (const auto& [a, b] : hole_pairs) g.tubes.emplace_back(lower_holes[a], upper_holes[b]);
    }
    // IoU of the group as placed. A nested pair of hole-free pieces needs
    // no boolean: the smaller lies inside the larger.
    if (!g.lower_pieces.empty() && !g.upper_pieces.empty()) {
      const bool simple = g.lower_contours.size() == 1 && g.upper_contours.size() == 1;
      const std::size_t l = g.lower_contours[0], u = g.upper_contours[0];
      if (simple && rel.upper_inside_lower(u, l)) {
        g.iou = lower.forest.nodes[l].area > 0 ? upper.forest.nodes[u].area / lower.forest.nodes[l].area : 0;
      } else if (simple && rel.lower_inside_upper(l, u)) {
        g.iou = upper.forest.nodes[u].area > 0 ? lower.forest.nodes[l].area / upper.forest.nodes[u].area : 0;
      } else {
        std::vector<Region> a, b;
        for (std::size_t i : g.lower_pieces) a.push_back(region_of(lower, out.lower[i]));
        for (std::size_t j : g.upper_pieces) b.push_back(region_of(upper, out.upper[j]));
        g.iou = likeness(a, b).iou;
      }
    }
  }
  return out;
}

}  // namespace lamina::reconstruct
