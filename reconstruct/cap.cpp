#include "reconstruct/cap.hpp"

#include <cmath>
#include <deque>
#include <limits>
#include <unordered_set>

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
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

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | b;
}

}  // namespace

CapOutput triangulate_regions(const CapInput& input) {
  CapOutput out;
  Cdt cdt;
  std::vector<Cdt::Vertex_handle> handles(input.points.size());
  std::vector<bool> used(input.points.size(), false);
  for (const CapLoop& loop : input.loops)
    for (std::uint32_t id : loop.ids) used[id] = true;
  for (std::size_t i = 0; i < input.points.size(); ++i) {
    if (!used[i]) continue;
    handles[i] = cdt.insert(Kernel::Point_2(input.points[i].x, input.points[i].y));
    handles[i]->info().id = static_cast<std::uint32_t>(i);
  }
  std::unordered_set<std::uint64_t> a_edges, b_edges;
  for (const CapLoop& loop : input.loops) {
    const std::size_t n = loop.ids.size();
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t u = loop.ids[k], v = loop.ids[(k + 1) % n];
      if (u == v) continue;
      cdt.insert_constraint(handles[u], handles[v]);
      if (loop.in_a) a_edges.insert(edge_key(u, v));
      if (loop.in_b) b_edges.insert(edge_key(u, v));
    }
  }
  if (cdt.dimension() < 2) return out;  // no loop, or nothing with an area
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v)
    if (v->info().id == k_no_id) ++out.added_vertices;
  // Flood from the outside, toggling membership across constrained edges.
  std::deque<Cdt::Face_handle> queue;
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info().state = -1;
  Cdt::Face_handle outside = cdt.infinite_face();
  outside->info().state = 0;
  queue.push_back(outside);
  // Every infinite face is outside.
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f)
    if (cdt.is_infinite(f) && f->info().state < 0) {
      f->info().state = 0;
      queue.push_back(f);
    }
  while (!queue.empty()) {
    Cdt::Face_handle f = queue.front();
    queue.pop_front();
    for (int i = 0; i < 3; ++i) {
      Cdt::Face_handle g = f->neighbor(i);
      if (g->info().state >= 0) continue;
      int state = f->info().state;
      if (f->is_constrained(i)) {
        const std::uint32_t u = f->vertex(Cdt::cw(i))->info().id, v = f->vertex(Cdt::ccw(i))->info().id;
        if (u != k_no_id && v != k_no_id) {
          if (a_edges.count(edge_key(u, v))) state ^= 1;
          if (b_edges.count(edge_key(u, v))) state ^= 2;
        }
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
    const std::uint32_t a = f->vertex(0)->info().id, b = f->vertex(1)->info().id, c = f->vertex(2)->info().id;
    if (a == k_no_id || b == k_no_id || c == k_no_id) continue;  // counted in added_vertices
    out.triangles[static_cast<std::size_t>(state)].push_back({a, b, c});
  }
  return out;
}

}  // namespace lamina::reconstruct
