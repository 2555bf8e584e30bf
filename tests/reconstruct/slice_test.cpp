#include "reconstruct/slice.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

#include <gtest/gtest.h>

#include "reconstruct/geometry.hpp"
#include "reconstruct/mesh_io.hpp"

namespace lamina::reconstruct {
namespace {

void add_quad(TriangleMesh& mesh, std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
  mesh.triangles.push_back({a, b, c});
  mesh.triangles.push_back({a, c, d});
}

TriangleMesh box(Point3 lo, Point3 hi) {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i)
    mesh.vertices.push_back({i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z});
  add_quad(mesh, 0, 2, 3, 1);
  add_quad(mesh, 4, 5, 7, 6);
  add_quad(mesh, 0, 1, 5, 4);
  add_quad(mesh, 2, 6, 7, 3);
  add_quad(mesh, 0, 4, 6, 2);
  add_quad(mesh, 1, 3, 7, 5);
  return mesh;
}

/// A torus around the z axis (lying) or around the y axis (standing), outward.
TriangleMesh torus(double major, double minor, bool standing, std::uint32_t around = 64, std::uint32_t tube = 32) {
  TriangleMesh mesh;
  for (std::uint32_t i = 0; i < around; ++i)
    for (std::uint32_t j = 0; j < tube; ++j) {
      const double u = 2 * std::numbers::pi * i / around, v = 2 * std::numbers::pi * j / tube;
      const Point3 p{(major + minor * std::cos(v)) * std::cos(u), (major + minor * std::cos(v)) * std::sin(u),
                     minor * std::sin(v)};
      mesh.vertices.push_back(standing ? Point3{p.x, -p.z, p.y} : p);  // a rotation about x keeps it outward
    }
  const auto at = [&](std::uint32_t i, std::uint32_t j) { return (i % around) * tube + (j % tube); };
  for (std::uint32_t i = 0; i < around; ++i)
    for (std::uint32_t j = 0; j < tube; ++j) add_quad(mesh, at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
  return mesh;
}

TEST(Slice, BoxGivesOneCounterClockwiseSquare) {
  const Slices slices = slice_mesh(box({0, 0, 0}, {10, 20, 10}), {5.0, 11.0});
  ASSERT_EQ(slices.contours.levels.size(), 2u);
  EXPECT_EQ(slices.contours.levels[0].z, 5.0);
  ASSERT_EQ(slices.contours.levels[0].contours.size(), 1u);
  const auto& square = slices.contours.levels[0].contours[0].points;
  EXPECT_NEAR(signed_area(square), 200.0, 1e-9);  // CCW around material for an outward mesh
  EXPECT_NEAR(perimeter(square), 60.0, 1e-9);
  EXPECT_NE(square.front(), square.back());  // the repeated end point is dropped
  EXPECT_TRUE(slices.contours.levels[1].contours.empty());  // above the box
  EXPECT_EQ(slices.open_polylines, 0u);
}

TEST(Slice, LyingTorusGivesAnOuterWallAndAHole) {
  const double major = 30, minor = 10;
  const Slices slices = slice_mesh(torus(major, minor, false), {0.3});
  const auto& contours = slices.contours.levels.at(0).contours;
  ASSERT_EQ(contours.size(), 2u);
  std::vector<double> areas{signed_area(contours[0].points), signed_area(contours[1].points)};
  std::sort(areas.begin(), areas.end());
  const double w = std::sqrt(minor * minor - 0.3 * 0.3);
  EXPECT_NEAR(areas[0], -std::numbers::pi * (major - w) * (major - w), 0.01 * std::numbers::pi * (major - w) * (major - w));
  EXPECT_NEAR(areas[1], std::numbers::pi * (major + w) * (major + w), 0.01 * std::numbers::pi * (major + w) * (major + w));
}

TEST(Slice, StandingTorusGivesTwoSectionsThroughItsHoleAndOneAbove) {
  const Slices slices = slice_mesh(torus(30, 10, true), {0.1, 35.0, 45.0});
  EXPECT_EQ(slices.contours.levels[0].contours.size(), 2u);
  EXPECT_EQ(slices.contours.levels[1].contours.size(), 1u);
  EXPECT_EQ(slices.contours.levels[2].contours.size(), 0u);
}

TEST(Slice, OpenSectionsAreCountedNotKept) {
  TriangleMesh mesh = box({0, 0, 0}, {10, 10, 10});
  mesh.triangles.erase(mesh.triangles.begin() + 4, mesh.triangles.begin() + 6);  // the y = 0 side
  const Slices slices = slice_mesh(mesh, {2.0, 4.0});
  EXPECT_EQ(slices.open_polylines, 2u);
  EXPECT_EQ(slices.open_levels, (std::vector<double>{2.0, 4.0}));
  EXPECT_TRUE(slices.contours.levels[0].contours.empty());
}

TEST(Slice, BadInputIsAnError) {
  EXPECT_THROW(slice_mesh({}, {1.0}), std::invalid_argument);
  EXPECT_THROW(slice_mesh(box({0, 0, 0}, {1, 1, 1}), {std::nan("")}), std::invalid_argument);
  EXPECT_THROW(generic_levels({}, 3), std::invalid_argument);
  EXPECT_THROW(generic_levels(box({0, 0, 0}, {1, 1, 1}), 0), std::invalid_argument);
  TriangleMesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  flat.triangles = {{0, 1, 2}};
  EXPECT_THROW(generic_levels(flat, 3), std::invalid_argument);
}

TEST(GenericLevels, AreEvenlySpreadAndAvoidVertexHeights) {
  // A box whose middle height 5 is a vertex height: the one level must move off it.
  TriangleMesh mesh = box({0, 0, 0}, {10, 10, 10});
  mesh.vertices.push_back({3, 3, 5});
  mesh.triangles.push_back({0, 1, 8});  // a spare triangle with a vertex at z = 5
  const std::vector<double> one = generic_levels(mesh, 1);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_NE(one[0], 5.0);
  EXPECT_GE(std::abs(one[0] - 5.0), 10.0 * 1e-3 * 0.999);
  EXPECT_LE(std::abs(one[0] - 5.0), 10.0 * 1e-3 * 1.001);

  const TriangleMesh sphere = read_mesh_file(std::filesystem::path(LAMINA_CGAL_MESHES) / "sphere966.off");
  double lo = 1e300, hi = -1e300;
  for (const auto& v : sphere.vertices) lo = std::min(lo, v.z), hi = std::max(hi, v.z);
  const std::vector<double> levels = generic_levels(sphere, 60);
  ASSERT_EQ(levels.size(), 60u);
  const double spacing = (hi - lo) / 60;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    EXPECT_NEAR(levels[i], lo + (i + 0.5) * spacing, spacing * 0.25);
    if (i > 0) {
      EXPECT_GT(levels[i], levels[i - 1]);
    }
    for (const auto& v : sphere.vertices) {
      ASSERT_GE(std::abs(v.z - levels[i]), spacing * 1e-3 * 0.999);
    }
  }
  const Slices slices = slice_mesh(sphere, levels);
  EXPECT_EQ(slices.open_polylines, 0u);
  for (const auto& level : slices.contours.levels) EXPECT_EQ(level.contours.size(), 1u) << level.z;
}

}  // namespace
}  // namespace lamina::reconstruct
