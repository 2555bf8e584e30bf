#include "reconstruct/cap.hpp"

#include <cmath>
#include <deque>
#include <limits>
#include <optional>
#include <type_traits>
#include <unordered_set>

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Constrained_triangulation_plus_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

namespace lamina::reconstruct {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
constexpr std::uint32_t k_no_id = std::numeric_limits<std::uint32_t>::max();
struct VertexInfo {
  std::uint32_t id = k_no_id;
};
struct FaceInfo {
  int state = -1;  ///< -1 unvisited, else bit 0 in A, bit 1 in B
};
using Vb = CGAL::Triangulation_vertex_base_with_info_2<VertexInfo, Kernel>;
using Fbi = CGAL::Triangulation_face_base_with_info_2<FaceInfo, Kernel>;
using Fb = CGAL::Constrained_triangulation_face_base_2<Kernel, Fbi>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<Kernel, Tds, CGAL::Exact_predicates_tag>;
// The constraint hierarchy: which vertices each inserted edge ends up
// through, when edges cross or pass through points.
using CdtPlus = CGAL::Constrained_triangulation_plus_2<Cdt>;

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | b;
}

// One triangulation of the loops. With a plain CDT (`Plus` false) the
// constraints are not tracked: nullopt when one was split (loops that
// cross, or an edge through another loop's point), for the caller to try
// the constraint hierarchy instead.
template <bool Plus>
std::optional<CapOutput> triangulate(const CapInput& input) {
  using T = std::conditional_t<Plus, CdtPlus, Cdt>;
  CapOutput out;
  T cdt;
  std::vector<typename T::Vertex_handle> handles(input.points.size());
  std::vector<bool> used(input.points.size(), false);
  for (const CapLoop& loop : input.loops)
    for (std::uint32_t id : loop.ids) used[id] = true;
  for (std::size_t i = 0; i < input.points.size(); ++i) {
    if (!used[i]) continue;
    handles[i] = cdt.insert(Kernel::Point_2(input.points[i].x, input.points[i].y));
    handles[i]->info().id = static_cast<std::uint32_t>(i);
  }
  // Each loop edge once (a constraint given twice is one), with the loops it bounds.
  using ConstraintId = std::conditional_t<Plus, typename CdtPlus::Constraint_id, int>;
  std::vector<std::vector<ConstraintId>> constraint_of(input.loops.size());
  for (std::size_t l = 0; l < input.loops.size(); ++l) {
    const CapLoop& loop = input.loops[l];
    const std::size_t n = loop.ids.size();
    constraint_of[l].resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t u = loop.ids[k], v = loop.ids[(k + 1) % n];
      if (u == v) continue;
      if constexpr (Plus) constraint_of[l][k] = cdt.insert_constraint(handles[u], handles[v]);
      else cdt.insert_constraint(handles[u], handles[v]);
    }
  }
  if constexpr (!Plus) {
    // Every loop edge must be one edge of the triangulation.
    for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v)
      if (v->info().id == k_no_id) return std::nullopt;
    for (const CapLoop& loop : input.loops)
      for (std::size_t k = 0; k < loop.ids.size(); ++k) {
        const std::uint32_t u = loop.ids[k], v = loop.ids[(k + 1) % loop.ids.size()];
        if (u != v && !cdt.is_edge(handles[u], handles[v])) return std::nullopt;
      }
  }
  // Points the triangulation added: numbered after the input's.
  const auto first_added = static_cast<std::uint32_t>(input.points.size());
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v)
    if (v->info().id == k_no_id) {
      v->info().id = first_added + static_cast<std::uint32_t>(out.added_points.size());
      out.added_points.push_back({v->point().x(), v->point().y()});
    }
  out.added_vertices = out.added_points.size();
  // The loops as triangulated, and the sub-edges each bounds.
  std::unordered_set<std::uint64_t> a_edges, b_edges;
  out.inserted.resize(input.loops.size());
  for (std::size_t l = 0; l < input.loops.size(); ++l) {
    const CapLoop& loop = input.loops[l];
    const std::size_t n = loop.ids.size();
    out.inserted[l].resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t u = loop.ids[k], v = loop.ids[(k + 1) % n];
      if (u == v) continue;
      std::vector<std::uint32_t> through{u, v};
      if constexpr (Plus) {
        through.clear();
        for (auto it = cdt.vertices_in_constraint_begin(constraint_of[l][k]); it != cdt.vertices_in_constraint_end(constraint_of[l][k]); ++it)
          through.push_back((*it)->info().id);
        if (!through.empty() && through.front() != u) std::reverse(through.begin(), through.end());
      }
      for (std::size_t j = 1; j + 1 < through.size(); ++j) out.inserted[l][k].push_back(through[j]);
      for (std::size_t j = 0; j + 1 < through.size(); ++j) {
        if (loop.in_a) a_edges.insert(edge_key(through[j], through[j + 1]));
        if (loop.in_b) b_edges.insert(edge_key(through[j], through[j + 1]));
      }
    }
  }
  if (cdt.dimension() < 2) return out;  // no loop, or nothing with an area
  // Flood from the outside, toggling membership across constrained edges.
  std::deque<typename T::Face_handle> queue;
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info().state = -1;
  // Every infinite face is outside.
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f)
    if (cdt.is_infinite(f)) {
      f->info().state = 0;
      queue.push_back(f);
    }
  while (!queue.empty()) {
    typename T::Face_handle f = queue.front();
    queue.pop_front();
    for (int i = 0; i < 3; ++i) {
      typename T::Face_handle g = f->neighbor(i);
      if (g->info().state >= 0) continue;
      int state = f->info().state;
      if (f->is_constrained(i)) {
        const std::uint32_t u = f->vertex(T::cw(i))->info().id, v = f->vertex(T::ccw(i))->info().id;
        if (a_edges.count(edge_key(u, v))) state ^= 1;
        if (b_edges.count(edge_key(u, v))) state ^= 2;
      }
      g->info().state = state;
      queue.push_back(g);
    }
  }
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    const int state = f->info().state;
    if (state < 0) continue;
    const auto& p0 = f->vertex(0)->point();
    const auto& p1 = f->vertex(1)->point();
    const auto& p2 = f->vertex(2)->point();
    out.area[static_cast<std::size_t>(state)] += 0.5 * std::abs((p1.x() - p0.x()) * (p2.y() - p0.y()) - (p1.y() - p0.y()) * (p2.x() - p0.x()));
    if (state == 0) continue;
    out.triangles[static_cast<std::size_t>(state)].push_back(
        {f->vertex(0)->info().id, f->vertex(1)->info().id, f->vertex(2)->info().id});
  }
  return out;
}

}  // namespace

CapOutput triangulate_regions(const CapInput& input) {
  // The plain triangulation first: the constraint hierarchy costs about a
  // third more and is needed only where loops cross.
  if (std::optional<CapOutput> out = triangulate<false>(input)) return std::move(*out);
  return *triangulate<true>(input);
}

}  // namespace lamina::reconstruct
