#include "reconstruct/correspondence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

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

// Relations between the contours of two levels, computed once per slab.
class ContourRelations {
 public:
  ContourRelations(const Level& lower, const Level& upper) : lower_(lower), upper_(upper) {
    std::vector<Segment> a, b;
    for (std::size_t c = 0; c < lower.contours.size(); ++c) append_segments(lower.contours[c].points, static_cast<std::uint32_t>(c), a);
    for (std::size_t c = 0; c < upper.contours.size(); ++c) append_segments(upper.contours[c].points, static_cast<std::uint32_t>(c), b);
    for (const auto& [i, j] : near_pairs(a, b, 0.0)) {
      if (crossing_.count(key(a[i].contour, b[j].contour))) continue;
      if (relate(a[i].a, a[i].b, b[j].a, b[j].b) != SegmentRelation::kDisjoint) crossing_.insert(key(a[i].contour, b[j].contour));
    }
    for (const Contour& c : lower.contours) lower_boxes_.push_back(bounding_box(c.points));
    for (const Contour& c : upper.contours) upper_boxes_.push_back(bounding_box(c.points));
  }

  /// Boundaries of lower contour l and upper contour u meet.
  bool cross(std::size_t l, std::size_t u) const { return crossing_.count(key(l, u)) != 0; }

  /// Upper contour u lies inside lower contour l (boundaries disjoint).
  bool upper_inside_lower(std::size_t u, std::size_t l) {
    if (cross(l, u) || !lower_boxes_[l].contains(upper_boxes_[u])) return false;
    auto [it, inserted] = upper_in_lower_.emplace(key(l, u), false);
    if (inserted) it->second = point_in_polygon(upper_.contours[u].points[0], lower_.contours[l].points);
    return it->second;
  }
  bool lower_inside_upper(std::size_t l, std::size_t u) {
    if (cross(l, u) || !upper_boxes_[u].contains(lower_boxes_[l])) return false;
    auto [it, inserted] = lower_in_upper_.emplace(key(l, u), false);
    if (inserted) it->second = point_in_polygon(lower_.contours[l].points[0], upper_.contours[u].points);
    return it->second;
  }
  const BoundingBox& lower_box(std::size_t l) const { return lower_boxes_[l]; }
  const BoundingBox& upper_box(std::size_t u) const { return upper_boxes_[u]; }
  bool any_crossing() const { return !crossing_.empty(); }

 private:
  const Level& lower_;
  const Level& upper_;
  std::unordered_set<std::uint64_t> crossing_;
  std::unordered_map<std::uint64_t, bool> upper_in_lower_, lower_in_upper_;
  std::vector<BoundingBox> lower_boxes_, upper_boxes_;
};

std::vector<std::size_t> contours_of(const Piece& p) {
  std::vector<std::size_t> c{p.outer};
  c.insert(c.end(), p.holes.begin(), p.holes.end());
  return c;
}

// Positive-area overlap of the material of two pieces with the boundaries
// of one of them given. Connected open regions whose boundaries are disjoint
// overlap iff a boundary curve of one lies inside the other; crossing
// boundaries always overlap near the crossing.
bool pieces_overlap(const Piece& p, const Piece& q, ContourRelations& rel) {
  if (!rel.lower_box(p.outer).overlaps(rel.upper_box(q.outer))) return false;
  const auto pc = contours_of(p), qc = contours_of(q);
  for (std::size_t l : pc)
    for (std::size_t u : qc)
      if (rel.cross(l, u)) return true;
  for (std::size_t u : qc) {
    if (!rel.upper_inside_lower(u, p.outer)) continue;
    bool in_hole = false;
    for (std::size_t h : p.holes) in_hole = in_hole || rel.upper_inside_lower(u, h);
    if (!in_hole) return true;
  }
  for (std::size_t l : pc) {
    if (!rel.lower_inside_upper(l, q.outer)) continue;
    bool in_hole = false;
    for (std::size_t h : q.holes) in_hole = in_hole || rel.lower_inside_upper(l, h);
    if (!in_hole) return true;
  }
  return false;
}

// Voids of two holes overlap (islands ignored).
bool holes_overlap(std::size_t l, std::size_t u, ContourRelations& rel) {
  return rel.cross(l, u) || rel.upper_inside_lower(u, l) || rel.lower_inside_upper(l, u);
}

Region region_of(const Level& level, const Piece& piece) {
  Region r;
  r.outer = level.contours[piece.outer].points;
  for (std::size_t h : piece.holes) r.holes.push_back(level.contours[h].points);
  return r;
}

}  // namespace

Correspondence correspond(const Level& lower, const Level& upper, const CorrespondenceOptions& options) {
  Correspondence out;
  out.lower = pieces_of(lower);
  out.upper = pieces_of(upper);
  const std::size_t nl = out.lower.size(), nu = out.upper.size();
  ContourRelations rel(lower, upper);
  UnionFind sets(nl + nu);
  std::vector<std::vector<std::size_t>> partners(nl);
  for (std::size_t i = 0; i < nl; ++i)
    for (std::size_t j = 0; j < nu; ++j)
      if (pieces_overlap(out.lower[i], out.upper[j], rel)) {
        sets.join(i, nl + j);
        partners[i].push_back(j);
      }
  std::vector<std::size_t> degree(nl + nu, 0);
  for (std::size_t i = 0; i < nl; ++i) {
    degree[i] = partners[i].size();
    for (std::size_t j : partners[i]) ++degree[nl + j];
  }
  // Lonely pieces on both sides: pair by shape likeness once centroids are
  // aligned (a big sideways shift), best first.
  std::vector<bool> by_shape(nl + nu, false);
  {
    std::vector<std::size_t> lonely_lower, lonely_upper;
    for (std::size_t i = 0; i < nl; ++i) if (degree[i] == 0) lonely_lower.push_back(i);
    for (std::size_t j = 0; j < nu; ++j) if (degree[nl + j] == 0) lonely_upper.push_back(j);
    struct Candidate { double iou; std::size_t i, j; };
    std::vector<Candidate> candidates;
    for (std::size_t i : lonely_lower)
      for (std::size_t j : lonely_upper) {
        if (out.lower[i].holes.size() != out.upper[j].holes.size()) continue;
        const Likeness like = aligned_likeness({region_of(lower, out.lower[i])}, {region_of(upper, out.upper[j])});
        if (like.iou >= options.min_shape_iou) candidates.push_back({like.iou, i, j});
      }
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) { return a.iou > b.iou; });
    for (const Candidate& c : candidates) {
      if (degree[c.i] != 0 || degree[nl + c.j] != 0) continue;
      sets.join(c.i, nl + c.j);
      degree[c.i] = degree[nl + c.j] = 1;
      by_shape[c.i] = by_shape[nl + c.j] = true;
    }
  }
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
  for (Group& g : out.groups) {
    for (std::size_t i : g.lower_pieces) for (std::size_t c : contours_of(out.lower[i])) g.lower_contours.push_back(c);
    for (std::size_t j : g.upper_pieces) for (std::size_t c : contours_of(out.upper[j])) g.upper_contours.push_back(c);
    GroupShape shape;
    shape.lower_pieces = g.lower_pieces.size();
    shape.upper_pieces = g.upper_pieces.size();
    // Holes of the group, matched by void overlap.
    std::vector<std::size_t> lower_holes, upper_holes;
    for (std::size_t i : g.lower_pieces) for (std::size_t h : out.lower[i].holes) lower_holes.push_back(h);
    for (std::size_t j : g.upper_pieces) for (std::size_t h : out.upper[j].holes) upper_holes.push_back(h);
    std::vector<std::size_t> lower_degree(lower_holes.size(), 0), upper_degree(upper_holes.size(), 0);
    std::vector<std::pair<std::size_t, std::size_t>> hole_pairs;
    for (std::size_t a = 0; a < lower_holes.size(); ++a)
      for (std::size_t b = 0; b < upper_holes.size(); ++b) {
        const bool overlap = g.by_shape ? lower_holes.size() == 1 : holes_overlap(lower_holes[a], upper_holes[b], rel);
        if (!overlap) continue;
        ++lower_degree[a], ++upper_degree[b];
        hole_pairs.emplace_back(lower_holes[a], upper_holes[b]);
      }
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
      g.tubes.insert(g.tubes.end(), hole_pairs.begin(), hole_pairs.end());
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
