#include "reconstruct/branch.hpp"

#include <algorithm>
#include <map>
#include <utility>

#include "reconstruct/cap.hpp"
#include "reconstruct/segment_index.hpp"

namespace lamina::reconstruct {
namespace {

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

}  // namespace

BranchResult build_branch(const Level& lower, const std::vector<std::size_t>& lower_contours,
                          const std::vector<std::uint32_t>& lower_base, const Level& upper,
                          const std::vector<std::size_t>& upper_contours, const std::vector<std::uint32_t>& upper_base,
                          SlabMesh& out) {
  BranchResult result;
  const double z_mid = 0.5 * (lower.z + upper.z);
  MidVertices mid;
  // Segments of both sides; `contour` indexes the group's list.
  std::vector<Segment> a, b;
  for (std::size_t k = 0; k < lower_contours.size(); ++k)
    append_segments(lower.contours[lower_contours[k]].points, static_cast<std::uint32_t>(k), a);
  for (std::size_t k = 0; k < upper_contours.size(); ++k)
    append_segments(upper.contours[upper_contours[k]].points, static_cast<std::uint32_t>(k), b);
  for (const Segment& s : a) mid.at(s.a);
  for (const Segment& s : b) mid.at(s.a);
  std::vector<std::vector<Insertion>> a_insert(a.size()), b_insert(b.size());
  for (const auto& [i, j] : near_pairs(a, b, 0.0)) {
    const Segment& s = a[i];
    const Segment& t = b[j];
    const SegmentRelation relation = relate(s.a, s.b, t.a, t.b);
    if (relation == SegmentRelation::kDisjoint) continue;
    if (relation == SegmentRelation::kCross) {
      const Point2 p = crossing_point(s.a, s.b, t.a, t.b);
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

  const std::uint32_t own_base = static_cast<std::uint32_t>(out.vertices.size());
  for (const Point2& p : mid.points()) out.vertices.push_back({p.x, p.y, z_mid});
  auto own = [&](std::uint32_t id) { return k_own_vertex | (own_base + id); };

  // Walls of A: edge (a_e, a_e+1) of the lower level up to its chain.
  for (std::size_t k = 0; k < lower_contours.size(); ++k) {
    const std::size_t n = a_chains[k].size();
    for (std::size_t e = 0; e < n; ++e) {
      const VertexRef l0 = k_lower_vertex | (lower_base[lower_contours[k]] + static_cast<std::uint32_t>(e));
      const VertexRef l1 = k_lower_vertex | (lower_base[lower_contours[k]] + static_cast<std::uint32_t>((e + 1) % n));
      const auto& top = a_chains[k][e];
      for (std::size_t j = 0; j + 1 < top.size(); ++j) out.triangles.push_back({l0, own(top[j + 1]), own(top[j])});
      out.triangles.push_back({l0, l1, own(top.back())});
    }
  }
  // Walls of B: its chain at mid-slab up to edge (b_e, b_e+1) of the upper level.
  for (std::size_t k = 0; k < upper_contours.size(); ++k) {
    const std::size_t n = b_chains[k].size();
    for (std::size_t e = 0; e < n; ++e) {
      const VertexRef u0 = k_upper_vertex | (upper_base[upper_contours[k]] + static_cast<std::uint32_t>(e));
      const VertexRef u1 = k_upper_vertex | (upper_base[upper_contours[k]] + static_cast<std::uint32_t>((e + 1) % n));
      const auto& bottom = b_chains[k][e];
      for (std::size_t i = 0; i + 1 < bottom.size(); ++i) out.triangles.push_back({own(bottom[i]), own(bottom[i + 1]), u0});
      out.triangles.push_back({own(bottom.back()), u1, u0});
    }
  }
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
  for (const auto& t : caps.triangles[1]) out.triangles.push_back({own(t[0]), own(t[1]), own(t[2])});
  for (const auto& t : caps.triangles[2]) out.triangles.push_back({own(t[0]), own(t[2]), own(t[1])});
  result.lower_only_area = caps.area[1];
  result.upper_only_area = caps.area[2];
  result.common_area = caps.area[3];
  result.added_vertices = caps.added_vertices;
  return result;
}

}  // namespace lamina::reconstruct
