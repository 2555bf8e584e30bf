// intersecting_triangles against an oracle: every pair of triangles tested
// with CGAL's exact predicates alone, on soups made to be degenerate (points
// on a few levels and on a coarse grid: coplanar fans, collinear corners,
// shared vertices and edges; points a rounding error off a line), where the
// floating-point filters inside must defer to exact arithmetic.

#include <algorithm>
#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/intersections.h>
#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"

namespace lamina::reconstruct {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Pairs = std::vector<std::pair<std::uint32_t, std::uint32_t>>;

Kernel::Point_3 cgal(const Point3& p) { return {p.x, p.y, p.z}; }

// The rules of intersecting_triangles (MeshCheck::self_intersections),
// decided by CGAL only.
bool oracle_intersect(const TriangleMesh& mesh, const std::array<std::uint32_t, 3>& a,
                      const std::array<std::uint32_t, 3>& b) {
  int shared = 0, ia = -1, ib = -1;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (a[i] == b[j]) ++shared, ia = i, ib = j;
  const auto p = [&](std::uint32_t v) { return cgal(mesh.vertices[v]); };
  if (shared == 3) return true;
  if (shared == 2) {
    std::uint32_t oa = 0, ob = 0;
    std::vector<std::uint32_t> edge;
    for (int i = 0; i < 3; ++i) {
      if (std::find(b.begin(), b.end(), a[i]) == b.end()) oa = a[i];
      else edge.push_back(a[i]);
      if (std::find(a.begin(), a.end(), b[i]) == a.end()) ob = b[i];
    }
    return CGAL::coplanar(p(edge[0]), p(edge[1]), p(oa), p(ob)) &&
           CGAL::coplanar_orientation(p(edge[0]), p(edge[1]), p(oa), p(ob)) == CGAL::POSITIVE;
  }
  const Kernel::Triangle_3 ta(p(a[0]), p(a[1]), p(a[2])), tb(p(b[0]), p(b[1]), p(b[2]));
  if (shared == 1)
    return CGAL::do_intersect(ta, Kernel::Segment_3(p(b[(ib + 1) % 3]), p(b[(ib + 2) % 3]))) ||
           CGAL::do_intersect(tb, Kernel::Segment_3(p(a[(ia + 1) % 3]), p(a[(ia + 2) % 3])));
  return CGAL::do_intersect(ta, tb);
}

Pairs oracle_pairs(const TriangleMesh& mesh, const std::vector<bool>* among) {
  const auto usable = [&](std::uint32_t t) {
    const auto& tri = mesh.triangles[t];
    return tri[0] != tri[1] && tri[1] != tri[2] && tri[0] != tri[2] &&
           !CGAL::collinear(cgal(mesh.vertices[tri[0]]), cgal(mesh.vertices[tri[1]]), cgal(mesh.vertices[tri[2]]));
  };
  Pairs pairs;
  for (std::uint32_t i = 0; i < mesh.triangles.size(); ++i)
    for (std::uint32_t j = i + 1; j < mesh.triangles.size(); ++j) {
      if (among != nullptr && !(*among)[i] && !(*among)[j]) continue;
      if (usable(i) && usable(j) && oracle_intersect(mesh, mesh.triangles[i], mesh.triangles[j])) pairs.emplace_back(i, j);
    }
  return pairs;
}

enum class Soup { kGrid, kLevels, kNearLine };

// Vertices from a small pool (so triangles share corners and edges), on
// three levels; triangles mostly with corners on two levels, like a slab's.
TriangleMesh soup(Soup kind, unsigned seed, std::size_t vertices, std::size_t triangles) {
  std::mt19937 random(seed);
  std::uniform_int_distribution<int> grid(0, 4), level(0, 2);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  TriangleMesh mesh;
  for (std::size_t i = 0; i < vertices; ++i) {
    const double z = 0.5 * level(random);
    switch (kind) {
      case Soup::kGrid: mesh.vertices.push_back({0.25 * grid(random), 0.25 * grid(random), z}); break;
      case Soup::kLevels: mesh.vertices.push_back({unit(random), unit(random), z}); break;
      case Soup::kNearLine: {
        // On the line y = x / 3 (not exact in binary) or a rounding error off it.
        const double x = unit(random);
        const int off = std::uniform_int_distribution<int>(-2, 2)(random);
        mesh.vertices.push_back({x, x / 3 + off * 1e-17, z});
        break;
      }
    }
  }
  std::uniform_int_distribution<std::uint32_t> pick(0, static_cast<std::uint32_t>(vertices - 1));
  for (std::size_t t = 0; t < triangles; ++t) mesh.triangles.push_back({pick(random), pick(random), pick(random)});
  return mesh;
}

struct Case {
  Soup kind;
  std::size_t vertices;
};

class IntersectingTrianglesOracle : public ::testing::TestWithParam<Case> {};

TEST_P(IntersectingTrianglesOracle, SamePairsAsExactPredicatesAlone) {
  std::size_t found = 0;
  for (unsigned seed = 1; seed <= 12; ++seed) {
    const TriangleMesh mesh = soup(GetParam().kind, seed, GetParam().vertices, 120);
    const Pairs all = oracle_pairs(mesh, nullptr);
    EXPECT_EQ(intersecting_triangles(mesh), all) << "seed " << seed;
    std::vector<bool> among(mesh.triangles.size());
    for (std::size_t t = 0; t < among.size(); ++t) among[t] = (t * 7 + seed) % 3 == 0;
    EXPECT_EQ(intersecting_triangles(mesh, among), oracle_pairs(mesh, &among)) << "seed " << seed;
    found += all.size();
  }
  // The soups are meant to cross: a test that finds nothing shows nothing.
  EXPECT_GT(found, 100u);
}

std::string case_name(const ::testing::TestParamInfo<Case>& info) {
  const char* names[] = {"grid", "levels", "near_line"};
  return std::string(names[static_cast<int>(info.param.kind)]) + "_" + std::to_string(info.param.vertices);
}

INSTANTIATE_TEST_SUITE_P(Soups, IntersectingTrianglesOracle,
                         ::testing::Values(Case{Soup::kGrid, 40}, Case{Soup::kGrid, 14}, Case{Soup::kLevels, 30},
                                           Case{Soup::kNearLine, 30}),
                         case_name);

}  // namespace
}  // namespace lamina::reconstruct
