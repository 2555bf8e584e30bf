// Sections of parts by level planes: what the arm's simulated operator traces.

#include "sim/section.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "sim/part.hpp"
#include "sim/primitives.hpp"

namespace lamina::sim {
namespace {

TEST(Section, SphereAtItsEquatorIsOneCircle) {
  const auto part = Part::load("sphere:20", PartOptions{1.0, Vec3{100, 100, 10}, false, nullptr});
  const auto curves = section(*part, 30);
  ASSERT_EQ(curves.size(), 1u);
  EXPECT_TRUE(curves[0].closed);
  EXPECT_NEAR(curve_area(curves[0]), std::numbers::pi * 400, 2 * std::numbers::pi * 20 * k_primitive_tolerance_mm);
  for (const auto& p : curves[0].points) {
    EXPECT_NEAR(std::hypot(p.x - 100, p.y - 100), 20, k_primitive_tolerance_mm);
    EXPECT_EQ(p.z, 30);
  }
}

TEST(Section, TorusGivesAnOuterWallAndAHoleDoubleTorusTwoHoles) {
  const double tolerance = 0.01;  // coarser than the default: loads faster, same topology
  const auto torus = Part::from_mesh(make_torus(30, 10, tolerance), PartOptions{1.0, Vec3{0, 0, 0}, false, nullptr});
  PartSlicer slicer(*torus);
  auto curves = slicer.at(10);
  ASSERT_EQ(curves.size(), 2u);
  std::sort(curves.begin(), curves.end(), [](const auto& a, const auto& b) { return curve_area(a) < curve_area(b); });
  EXPECT_NEAR(curve_area(curves[0]), std::numbers::pi * 20 * 20, 2 * std::numbers::pi * 20 * tolerance);
  EXPECT_NEAR(curve_area(curves[1]), std::numbers::pi * 40 * 40, 2 * std::numbers::pi * 40 * tolerance);
  EXPECT_NEAR(curve_length(curves[1]), 2 * std::numbers::pi * 40, 2 * std::numbers::pi * tolerance);
  EXPECT_TRUE(slicer.at(25).empty());  // above
  EXPECT_TRUE(slicer.at(-1).empty());  // below

  const auto pretzel = Part::from_mesh(make_double_torus(20, 6, 0.02));
  EXPECT_EQ(section(*pretzel, 6).size(), 3u);  // one outer wall, two holes
}

TEST(Section, BoxIsARectangle) {
  const auto part = Part::load("box:30,20,10", PartOptions{1.0, Vec3{50, 50, 0}, false, nullptr});
  const auto curves = section(*part, 5);
  ASSERT_EQ(curves.size(), 1u);
  EXPECT_NEAR(curve_area(curves[0]), 600, 1e-9);
  EXPECT_NEAR(curve_length(curves[0]), 100, 1e-9);
}

}  // namespace
}  // namespace lamina::sim
