// The nominal: signed distance against shapes whose distance is known in
// closed form, at faces, edges and vertices, from both sides; repairs of a
// soup and of an inward mesh; the placement.
#include "reconstruct/nominal.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tests/reconstruct/inspection_parts.hpp"

namespace lamina::reconstruct {
namespace {

using test::operator-;

/// An axis-aligned box of the given size as 12 outward triangles, corner at the origin.
TriangleMesh box_mesh(double x, double y, double z) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {x, 0, 0}, {x, y, 0}, {0, y, 0}, {0, 0, z}, {x, 0, z}, {x, y, z}, {0, y, z}};
  m.triangles = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                 {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  return m;
}

/// The exact signed distance to that box.
double box_distance(const Point3& p, double x, double y, double z) {
  const double dx = std::max(-p.x, p.x - x), dy = std::max(-p.y, p.y - y), dz = std::max(-p.z, p.z - z);
  const double outside = std::hypot(std::max(dx, 0.0), std::max(dy, 0.0), std::max(dz, 0.0));
  return outside + std::min(std::max({dx, dy, dz}), 0.0);
}

TEST(Nominal, SignedDistanceToABoxMatchesTheClosedFormEverywhere) {
  const Nominal nominal(box_mesh(40, 30, 20));
  std::mt19937 random(7);
  std::uniform_real_distribution<double> u(-10, 50);
  int outside = 0, inside = 0;
  for (int i = 0; i < 20000; ++i) {
    const Point3 p{u(random), u(random) * 0.8, u(random) * 0.55};
    const double expected = box_distance(p, 40, 30, 20);
    const ClosestPoint c = nominal.closest(p);
    ASSERT_NEAR(c.signed_distance, expected, 1e-9) << p.x << " " << p.y << " " << p.z;
    (expected > 0 ? outside : inside)++;
  }
  EXPECT_GT(outside, 1000);
  EXPECT_GT(inside, 1000);
}

TEST(Nominal, TheSignIsRightNearEdgesAndCornersWhereFaceNormalsDisagree) {
  // Points just outside an edge or a corner are closest to the edge or the
  // corner itself; one face's normal alone gives the wrong side for some.
  const Nominal nominal(box_mesh(10, 10, 10));
  for (double e : {1e-3, 0.1, 2.0}) {
    for (const Point3& p : {Point3{10 + e, 10 + e, 5}, Point3{-e, 5, -e}, Point3{10 + e, -e, 10 + e}, Point3{-e, -e, -e},
                            Point3{5, 10 + e, 10 + e}}) {
      EXPECT_GT(nominal.closest(p).signed_distance, 0) << p.x << " " << p.y << " " << p.z;
    }
    for (const Point3& p : {Point3{10 - e, 10 - e, 5}, Point3{e, e, e}, Point3{10 - e, e, 10 - e}}) {
      EXPECT_LT(nominal.closest(p).signed_distance, 0) << p.x << " " << p.y << " " << p.z;
    }
  }
}

TEST(Nominal, AnInwardMeshIsTurnedOutwardAndSaysSo) {
  TriangleMesh inward = box_mesh(10, 10, 10);
  for (auto& t : inward.triangles) std::swap(t[1], t[2]);
  const Nominal nominal(inward);
  EXPECT_TRUE(nominal.report().reoriented);
  EXPECT_TRUE(nominal.report().closed);
  EXPECT_GT(nominal.closest({20, 5, 5}).signed_distance, 0);
  EXPECT_LT(nominal.closest({5, 5, 5}).signed_distance, 0);
}

TEST(Nominal, AnStlSoupIsMergedIntoOneClosedSurface) {
  // STL repeats every vertex per face; and one face flipped.
  const TriangleMesh box = box_mesh(10, 20, 30);
  TriangleMesh soup;
  for (std::size_t f = 0; f < box.triangles.size(); ++f) {
    auto t = box.triangles[f];
    if (f == 3) std::swap(t[1], t[2]);
    const auto base = static_cast<std::uint32_t>(soup.vertices.size());
    for (std::uint32_t i : t) soup.vertices.push_back(box.vertices[i]);
    soup.triangles.push_back({base, base + 1, base + 2});
  }
  const Nominal nominal(soup, "soup.stl");
  EXPECT_EQ(nominal.report().vertices, 8u);
  EXPECT_TRUE(nominal.report().closed);
  EXPECT_NEAR(nominal.report().area_mm2, 2 * (200 + 300 + 600), 1e-9);
  EXPECT_NEAR(nominal.closest({5, 10, 40}).signed_distance, 10, 1e-12);
  EXPECT_NEAR(nominal.closest({5, 10, 29}).signed_distance, -1, 1e-12);
}

TEST(Nominal, AHintGivesTheSameAnswer) {
  const Nominal nominal(test::make_blob(3, 60, 4));
  std::mt19937 random(11);
  std::normal_distribution<double> g(0, 1);
  ClosestPoint hint = nominal.closest({0, 0, 0});
  for (int i = 0; i < 2000; ++i) {
    const Point3 p{30 * g(random), 20 * g(random), 15 + 10 * g(random)};
    const ClosestPoint plain = nominal.closest(p);
    const ClosestPoint hinted = nominal.closest(p, hint);
    EXPECT_NEAR(hinted.signed_distance, plain.signed_distance, 1e-9);
    hint = hinted;
  }
}

TEST(Nominal, SurfaceMomentsOfABoxAreItsOwn) {
  const Nominal nominal(box_mesh(40, 20, 10));
  const Point3 c = nominal.surface_centroid();
  EXPECT_NEAR(c.x, 20, 1e-9);
  EXPECT_NEAR(c.y, 10, 1e-9);
  EXPECT_NEAR(c.z, 5, 1e-9);
  const auto m = nominal.surface_covariance();
  EXPECT_GT(m[0], m[4]);
  EXPECT_GT(m[4], m[8]);
  EXPECT_NEAR(m[1], 0, 1e-9);
}

TEST(Nominal, NothingWithAnAreaIsAClearError) {
  TriangleMesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.triangles = {{0, 1, 2}};
  EXPECT_THROW(Nominal(flat, "flat.stl"), InspectionError);
  EXPECT_THROW(Nominal(TriangleMesh{}, "empty.stl"), InspectionError);
  try {
    Nominal::load("/nonexistent/part.stl");
    FAIL() << "no error";
  } catch (const InspectionError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/part.stl"), std::string::npos) << e.what();
  }
}

TEST(Nominal, PlaceMovesTheBoundingBoxBottomCentre) {
  const TriangleMesh placed = place_mesh(box_mesh(10, 20, 30), {150, 150, 5});
  Box3 box;
  for (const auto& v : placed.vertices) box.add(v);
  EXPECT_DOUBLE_EQ(box.min.x, 145);
  EXPECT_DOUBLE_EQ(box.max.y, 160);
  EXPECT_DOUBLE_EQ(box.min.z, 5);
}

}  // namespace
}  // namespace lamina::reconstruct
