// The inspection of a scan against its nominal, on generated parts without
// rotational symmetry (drafted blocks, lumps, CGAL's elephant), scanned in
// levels with probe noise: against their own nominal; moved by shifts and
// tilts drawn at random, with a bump the nominal does not have; misplaced
// far; seen from too few levels; and nowhere near the nominal.
#include "reconstruct/inspect.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "reconstruct/best_fit.hpp"
#include "tests/reconstruct/inspection_parts.hpp"

namespace lamina::reconstruct {
namespace {

using test::operator+;
using test::operator-;
using test::operator*;

constexpr double k_noise = 0.002;  // mm, one sigma per axis: [sim] noise's default

Box3 bounds_of(const TriangleMesh& m) {
  Box3 box;
  for (const auto& v : m.vertices) box.add(v);
  return box;
}

Point3 centre_of(const Box3& b) { return 0.5 * (b.min + b.max); }

InspectionInput scan(const TriangleMesh& part, double spacing, std::mt19937& random, double noise = k_noise) {
  const Box3 box = bounds_of(part);
  return {test::scan_levels(part, box.min.z + 0.5 * spacing, box.max.z, spacing, 1.0, noise, random), {}};
}

struct PartCase {
  const char* name;
  TriangleMesh (*make)(unsigned seed);
};

TriangleMesh blob(unsigned seed) { return test::make_blob(seed, 60, 5); }
TriangleMesh block(unsigned seed) { return test::make_drafted_block(seed, 50, 30, 0.8); }
TriangleMesh elephant(unsigned) { return test::load_cgal_part("elephant", 70, 1); }

const PartCase k_parts[] = {{"blob", blob}, {"drafted_block", block}, {"elephant", elephant}};

class InspectParts : public ::testing::TestWithParam<PartCase> {};

TEST_P(InspectParts, AgainstItsOwnNominalTheDeviationIsTheProbeNoise) {
  std::mt19937 random(21);
  const TriangleMesh part = GetParam().make(5);
  const Nominal nominal(part);
  const InspectionInput input = scan(part, 1.5, random);
  for (Alignment alignment : {Alignment::none, Alignment::best_fit}) {
    InspectOptions options;
    options.alignment = alignment;
    options.tolerance = {-0.01, 0.01};
    const Inspection result = inspect(nominal, input, options);
    const DeviationStats& s = result.overall;
    ASSERT_GT(s.count, 1000u);
    // The noise along the surface normal has sigma k_noise.
    EXPECT_NEAR(s.sigma, k_noise, 0.15 * k_noise) << to_string(alignment);
    EXPECT_LT(std::abs(s.mean), 4 * k_noise / std::sqrt(static_cast<double>(s.count)) + 2e-5) << to_string(alignment);
    std::size_t within = 0;
    for (const auto& level : result.levels)
      for (const auto& p : level.points) within += std::abs(p.deviation) <= 3 * k_noise;
    EXPECT_GE(static_cast<double>(within) / static_cast<double>(s.count), 0.99) << to_string(alignment);
    EXPECT_EQ(s.within_tolerance, 1.0);
    if (alignment == Alignment::best_fit) {
      // Nothing to correct: the fit stays within a micrometre.
      EXPECT_LT(result.transform.displacement_bound(nominal.bounds().min, nominal.bounds().max), 0.001);
      EXPECT_EQ(result.fit.constrained, 6);
    }
    EXPECT_EQ(result.levels.size(), input.levels.size());
  }
}

TEST_P(InspectParts, BestFitRecoversShiftAndTiltAndTheBumpShowsAtItsPlace) {
  // For several draws: a 0.5 mm bump 10 mm across on a side of the part, then
  // the part moved 1 mm in a random direction and tilted 0.5 degrees about a
  // random axis. The nominal is the part as drawn.
  const TriangleMesh drawn = GetParam().make(9);
  const Nominal nominal(drawn);
  const Point3 centre = centre_of(nominal.bounds());
  std::mt19937 random(1234);
  std::uniform_real_distribution<double> azimuth(0, 2 * std::numbers::pi);
  for (int draw = 0; draw < 3; ++draw) {
    const test::Bump bump = test::bump_site(drawn, azimuth(random));
    const RigidTransform motion = test::random_motion(random, centre, 1.0, 0.5);
    const TriangleMesh part = test::transformed(test::add_bump(drawn, bump), motion);
    const InspectionInput input = scan(part, 1.0, random);
    InspectOptions options;
    options.alignment = Alignment::best_fit;
    options.start = FitStart::placement;
    const Inspection result = inspect(nominal, input, options);
    SCOPED_TRACE(std::string(GetParam().name) + " draw " + std::to_string(draw));
    ASSERT_TRUE(result.fit.converged);
    EXPECT_EQ(result.fit.constrained, 6);
    // The fit undoes the motion: what is left of it at the part's centre, and its angle.
    const RigidTransform left = result.transform * motion;
    const double shift_error = test::norm3(left.apply(centre) - centre);
    const double tilt_error_deg = left.rotation_angle() * 180 / std::numbers::pi;
    EXPECT_LT(shift_error, 0.02);
    EXPECT_LT(tilt_error_deg, 0.01);
    // The bump, in the nominal's frame: its height fitted to its known profile,
    // and the highest point near it.
    double fit_num = 0, fit_den = 0, peak = -1;
    Point3 peak_at{};
    for (const auto& level : result.levels)
      for (const auto& p : level.points) {
        const Point3 q = result.transform.apply(p.surface);
        const double profile = test::bump_profile(test::norm3(q - bump.centre), bump.radius_mm);
        if (profile <= 0) continue;
        fit_num += profile * p.deviation;
        fit_den += profile * profile;
        if (p.deviation > peak) peak = p.deviation, peak_at = q;
      }
    ASSERT_GT(fit_den, 0) << "no level crossed the bump";
    EXPECT_NEAR(fit_num / fit_den, 0.5, 0.05);
    EXPECT_NEAR(peak, 0.5, 0.05);
    EXPECT_LT(test::norm3(peak_at - bump.centre), 1.5);
    // Away from the bump the part is as drawn.
    EXPECT_LT(result.fit.inlier_rms_mm, 3 * k_noise);
    std::printf("[ figures  ] %s draw %d: shift error %.4f mm, tilt error %.5f deg, bump %.4f mm (peak %.4f), "
                "%d iterations, rms %.4f mm, %zu points\n",
                GetParam().name, draw, shift_error, tilt_error_deg, fit_num / fit_den, peak, result.fit.iterations,
                result.fit.rms_mm, result.overall.count);
  }
}

INSTANTIATE_TEST_SUITE_P(Parts, InspectParts, ::testing::ValuesIn(k_parts),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(BestFit, FromFarOffThePrincipalAxesFindThePart) {
  // Moved 15 mm and turned 150 degrees: too far for ICP from the placement.
  const TriangleMesh drawn = test::make_blob(17, 60, 4);
  const Nominal nominal(drawn);
  const Point3 centre = centre_of(nominal.bounds());
  std::mt19937 random(5);
  for (int draw = 0; draw < 3; ++draw) {
    const RigidTransform motion = test::random_motion(random, centre, 15, 150);
    const InspectionInput input = scan(test::transformed(drawn, motion), 2.0, random);
    InspectOptions options;
    options.alignment = Alignment::best_fit;
    options.start = FitStart::automatic;
    const Inspection result = inspect(nominal, input, options);
    const RigidTransform left = result.transform * motion;
    EXPECT_LT(test::norm3(left.apply(centre) - centre), 0.02) << "draw " << draw;
    EXPECT_LT(left.rotation_angle() * 180 / std::numbers::pi, 0.01) << "draw " << draw;
    EXPECT_EQ(result.fit.start, FitStart::principal_axes) << "draw " << draw;
    EXPECT_LT(result.overall.rms, 3 * k_noise);
  }
}

TEST(BestFit, AutomaticKeepsThePlacementWhenItIsRight) {
  const TriangleMesh drawn = test::make_drafted_block(3, 50, 30, 1.0);
  const Nominal nominal(drawn);
  std::mt19937 random(8);
  const RigidTransform motion = test::random_motion(random, centre_of(nominal.bounds()), 0.3, 0.2);
  const InspectionInput input = scan(test::transformed(drawn, motion), 2.0, random);
  const auto all = [&] {
    std::vector<ProbePoint> points;
    for (const auto& l : input.levels) points.insert(points.end(), l.points.begin(), l.points.end());
    return points;
  }();
  const FitResult fit = best_fit(nominal, all, RigidTransform{}, FitStart::automatic);
  EXPECT_EQ(fit.start, FitStart::placement);
  EXPECT_LT((fit.transform * motion).rotation_angle() * 180 / std::numbers::pi, 0.01);
}

TEST(BestFit, DirectionsTheLevelsDoNotPinDownStayAtThePlacement) {
  // A prism with vertical walls seen on one level only: its height and its
  // tilts are not in the points; the fit must not wander along them.
  const TriangleMesh drawn = test::make_drafted_block(4, 50, 30, 1.0, 0, 0);
  const Nominal nominal(drawn);
  std::mt19937 random(9);
  InspectionInput input = scan(drawn, 1.0, random);
  input.levels = {input.levels[input.levels.size() / 2]};
  std::vector<ProbePoint> points = input.levels.front().points;
  // Shift the scan by 0.3 mm in plan: the fit finds that, and nothing else.
  for (auto& p : points) p.position = p.position + Point3{0.3, -0.2, 0};
  const FitResult fit = fit_to_nominal(nominal, points, RigidTransform{});
  EXPECT_EQ(fit.constrained, 3);
  EXPECT_NEAR(fit.transform.offset().z, 0, 1e-6);
  const RigidTransform left = fit.transform * RigidTransform::translation({0.3, -0.2, 0});
  EXPECT_LT(left.displacement_bound(nominal.bounds().min, nominal.bounds().max), 0.05);
}

TEST(Inspect, BallCentresAreCompensatedAlongTheNominalNormal) {
  // Ball centres of a 1 mm stylus touching the part: each one mm out along
  // the surface normal, whatever the slope. Their deviation is the surface's.
  const TriangleMesh drawn = test::make_blob(2, 60, 5);
  const Nominal nominal(drawn);
  std::mt19937 random(3);
  InspectionInput input = scan(drawn, 2.0, random, 0);
  for (auto& level : input.levels)
    for (auto& p : level.points) {
      const ClosestPoint c = nominal.closest(p.position);
      p = {p.position + 1.0 * c.normal, 1.0};
    }
  const Inspection result = inspect(nominal, input, {});
  // Exact but where a ball of the polyhedral nominal would have touched a
  // neighbouring face first (in a concave fold, a few micrometres).
  std::size_t exact = 0;
  for (const auto& level : result.levels)
    for (const auto& p : level.points) {
      exact += std::abs(p.deviation) < 1e-6;
      EXPECT_LT(std::abs(p.deviation), 0.006);
      // The surface point it reports is where the deviation says.
      EXPECT_NEAR(nominal.closest(p.surface).signed_distance, p.deviation, 1e-5);
    }
  EXPECT_GT(static_cast<double>(exact) / static_cast<double>(result.overall.count), 0.95);
}

TEST(Inspect, ANominalThatDoesNotOverlapTheScanIsAClearError) {
  const TriangleMesh drawn = test::make_drafted_block(1, 50, 30, 2.0);
  const Nominal nominal(drawn);
  std::mt19937 random(4);
  const InspectionInput input = scan(test::transformed(drawn, RigidTransform::translation({150, 150, 0})), 2.0, random);
  for (Alignment alignment : {Alignment::none, Alignment::best_fit}) {
    InspectOptions options;
    options.alignment = alignment;
    try {
      inspect(nominal, input, options);
      FAIL() << "no error";
    } catch (const InspectionError& e) {
      EXPECT_NE(std::string(e.what()).find("do not overlap"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("place"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(inspect(nominal, InspectionInput{}, {}), InspectionError);
  InspectOptions bad;
  bad.tolerance = {0.1, -0.1};
  EXPECT_THROW(inspect(nominal, scan(drawn, 2.0, random), bad), InspectionError);
}

TEST(Inspect, StatisticsPerLevelAndOverall) {
  const DeviationStats s = deviation_stats({-0.2, 0.0, 0.05, 0.1, 0.25}, {-0.1, 0.1});
  EXPECT_EQ(s.count, 5u);
  EXPECT_DOUBLE_EQ(s.min, -0.2);
  EXPECT_DOUBLE_EQ(s.max, 0.25);
  EXPECT_NEAR(s.mean, 0.04, 1e-15);
  EXPECT_NEAR(s.rms, std::sqrt((0.04 + 0 + 0.0025 + 0.01 + 0.0625) / 5), 1e-15);
  EXPECT_NEAR(s.sigma, std::sqrt((0.0576 + 0.0016 + 0.0001 + 0.0036 + 0.0441) / 5), 1e-15);
  EXPECT_DOUBLE_EQ(s.within_tolerance, 0.6);
  EXPECT_EQ(deviation_stats({}, {}).count, 0u);
  // A uniform offset: sigma 0 where a one-pass formula would cancel badly.
  EXPECT_NEAR(deviation_stats(std::vector<double>(1000, 1000.001), {}).sigma, 0, 1e-10);
}

TEST(Inspect, OneLevelPerDistinctHeightOfAMeshsVertices) {
  TriangleMesh m;
  for (int level = 0; level < 4; ++level)
    for (int k = 0; k < 6; ++k) m.vertices.push_back({std::cos(k), std::sin(k), 2.0 * level});
  m.vertices.push_back({0, 0, -1});  // a lone vertex: no level
  const InspectionInput input = probe_points_of_mesh(m);
  ASSERT_EQ(input.levels.size(), 4u);
  EXPECT_EQ(input.other.size(), 1u);
  EXPECT_DOUBLE_EQ(input.levels[2].z, 4.0);
  EXPECT_EQ(input.levels[2].points.size(), 6u);
  EXPECT_DOUBLE_EQ(default_coverage_radius(input), 2.0);
}

TEST(Coverage, TheTopAndBottomOfABlockScannedOnItsWallsAreNotMeasured) {
  const TriangleMesh drawn = test::make_drafted_block(6, 50, 30, 1.0);
  const Nominal nominal(drawn);
  std::mt19937 random(10);
  const InspectionInput input = scan(drawn, 1.0, random);  // levels 0.5 .. 29.5 mm
  InspectOptions options;
  options.coverage_radius_mm = 1.0;
  const Inspection result = inspect(nominal, input, options);
  const Coverage& c = result.coverage;
  // Top and bottom faces, less a band of about the radius along their edges.
  double top = 0, bottom = 0;
  for (const auto& t : drawn.triangles) {
    const Point3 n = test::cross3(drawn.vertices[t[1]] - drawn.vertices[t[0]], drawn.vertices[t[2]] - drawn.vertices[t[0]]);
    const double a = 0.5 * test::norm3(n);
    if (n.z > 0.99 * 2 * a) top += a;
    if (n.z < -0.99 * 2 * a) bottom += a;
  }
  ASSERT_GE(c.regions.size(), 2u);
  EXPECT_GT(c.not_measured_area_mm2, 0.8 * (top + bottom));
  EXPECT_LT(c.not_measured_area_mm2, 1.02 * (top + bottom));
  const Box3 box = bounds_of(drawn);
  // The two largest regions: one at the top, one at the bottom, facing that way.
  const auto& r0 = c.regions[0];
  const auto& r1 = c.regions[1];
  const bool top_first = r0.centroid.z > r1.centroid.z;
  const auto& up = top_first ? r0 : r1;
  const auto& down = top_first ? r1 : r0;
  EXPECT_NEAR(up.centroid.z, box.max.z, 0.01);
  EXPECT_NEAR(down.centroid.z, box.min.z, 0.01);
  EXPECT_GT(up.normal.z, 0.99);
  EXPECT_LT(down.normal.z, -0.99);
  // The walls are measured: little else is left.
  double rest = 0;
  for (std::size_t i = 2; i < c.regions.size(); ++i) rest += c.regions[i].area_mm2;
  EXPECT_LT(rest, 0.01 * (top + bottom));
}

TEST(Coverage, AScanOfHalfThePartLeavesTheOtherHalf) {
  const TriangleMesh drawn = test::make_blob(12, 60, 4);
  const Nominal nominal(drawn);
  std::mt19937 random(13);
  InspectionInput input = scan(drawn, 1.0, random);
  const Box3 box = bounds_of(drawn);
  const double mid = 0.5 * (box.min.z + box.max.z);
  std::erase_if(input.levels, [&](const InspectionLevel& l) { return l.z > mid; });
  InspectOptions options;
  options.coverage_radius_mm = 1.0;
  const Inspection result = inspect(nominal, input, options);
  // About half the area (the upper half of a lump is about half of it).
  EXPECT_GT(result.coverage.not_measured_area_mm2, 0.3 * nominal.report().area_mm2);
  EXPECT_LT(result.coverage.not_measured_area_mm2, 0.7 * nominal.report().area_mm2);
  EXPECT_GT(result.coverage.regions.front().centroid.z, mid);
  EXPECT_GT(result.coverage.regions.front().box.max.z, box.max.z - 0.5);
}

TEST(Coverage, NoPointAtAllLeavesEachBodyOneRegionOfItsWholeArea) {
  // Nothing measured (an inspection asked for before the first level): a
  // closed lump is one region, joined across all its triangles; two bodies
  // apart are two.
  const TriangleMesh lump = test::make_blob(16, 40, 3);
  const Coverage one = measure_coverage(Nominal(lump), {}, 1.0);
  ASSERT_EQ(one.regions.size(), 1u);
  EXPECT_NEAR(one.not_measured_area_mm2, one.nominal_area_mm2, 1e-9 * one.nominal_area_mm2);
  EXPECT_NEAR(one.regions[0].area_mm2, one.nominal_area_mm2, 1e-9 * one.nominal_area_mm2);
  TriangleMesh two = lump;
  const TriangleMesh block = test::transformed(test::make_drafted_block(2, 20, 10, 2.0), RigidTransform::translation({80, 0, 0}));
  const auto base = static_cast<std::uint32_t>(two.vertices.size());
  two.vertices.insert(two.vertices.end(), block.vertices.begin(), block.vertices.end());
  for (const auto& t : block.triangles) two.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  const Nominal both(two);
  const Coverage split = measure_coverage(both, {}, 1.0);
  ASSERT_EQ(split.regions.size(), 2u);
  EXPECT_NEAR(split.regions[0].area_mm2 + split.regions[1].area_mm2, both.report().area_mm2, 1e-6);
  EXPECT_GT(std::max(split.regions[0].centroid.x, split.regions[1].centroid.x), 70);
  EXPECT_LT(std::min(split.regions[0].centroid.x, split.regions[1].centroid.x), 10);
  EXPECT_THROW(measure_coverage(both, {}, 0), InspectionError);
}

TEST(Coverage, TwoGapsInTheWallsAreTwoRegionsAtTheirPlacesWithTheirAreas) {
  // Hits taken out of two windows of the lump's side (heights and azimuths
  // drawn at random, on opposite sides): each window is one region, whatever
  // the triangles it crosses, where the window is, about its area.
  const TriangleMesh drawn = test::make_blob(14, 60, 5);
  const Nominal nominal(drawn);
  const Box3 box = bounds_of(drawn);
  const Point3 axis = centre_of(box);
  std::mt19937 random(15);
  std::uniform_real_distribution<double> u(0, 1);
  for (int draw = 0; draw < 3; ++draw) {
    SCOPED_TRACE("draw " + std::to_string(draw));
    struct Window {
      double z0, z1, a0, a1;
      bool holds(const Point3& p) const {
        const double a = std::atan2(p.y, p.x);
        return p.z >= z0 && p.z <= z1 && ((a >= a0 && a <= a1) || (a + 2 * std::numbers::pi >= a0 && a + 2 * std::numbers::pi <= a1));
      }
    };
    const double height = box.max.z - box.min.z;
    std::vector<Window> windows;
    const double first = 2 * std::numbers::pi * u(random) - std::numbers::pi;
    for (int k = 0; k < 2; ++k) {
      const double z0 = box.min.z + height * (0.3 + 0.1 * u(random));
      const double a0 = first + k * std::numbers::pi;
      windows.push_back({z0, z0 + 8 + 2 * u(random), a0, a0 + 0.45 + 0.2 * u(random)});
    }
    InspectionInput input = scan(drawn, 1.0, random);
    for (auto& level : input.levels)
      std::erase_if(level.points, [&](const ProbePoint& p) {
        const Point3 q = p.position - Point3{axis.x, axis.y, 0};
        return windows[0].holds(q) || windows[1].holds(q);
      });
    InspectOptions options;
    options.coverage_radius_mm = 1.0;
    const Inspection result = inspect(nominal, input, options);
    for (const Window& w : windows) {
      // The window's own area and centroid on the nominal.
      double area = 0;
      Point3 weighted{0, 0, 0};
      for (const auto& t : drawn.triangles) {
        const Point3 a = drawn.vertices[t[0]], b = drawn.vertices[t[1]], c = drawn.vertices[t[2]];
        const Point3 g = (1.0 / 3) * (a + b + c);
        if (!w.holds(g - Point3{axis.x, axis.y, 0})) continue;
        const double s = 0.5 * test::norm3(test::cross3(b - a, c - a));
        area += s;
        weighted = weighted + s * g;
      }
      ASSERT_GT(area, 0);
      const Point3 at = (1 / area) * weighted;
      // Regions centred in the window: exactly one.
      std::vector<const NotMeasuredRegion*> here;
      for (const auto& r : result.coverage.regions)
        if (w.holds(r.centroid - Point3{axis.x, axis.y, 0})) here.push_back(&r);
      ASSERT_EQ(here.size(), 1u) << "window at z " << w.z0 << " azimuth " << w.a0;
      const NotMeasuredRegion& r = *here.front();
      // Hits 1 mm apart along the window's edge measure a band of about 1 mm
      // inside it: less than the window, well more than half of it.
      EXPECT_GT(r.area_mm2, 0.5 * area);
      EXPECT_LT(r.area_mm2, 1.05 * area);
      EXPECT_LT(test::norm3(r.centroid - at), 1.5);
      // It faces out of the side it is on.
      EXPECT_GT(test::dot3(r.normal, test::unit3(Point3{at.x - axis.x, at.y - axis.y, 0})), 0.5);
      std::printf("[ figures  ] gap %.1f mm2 on the nominal, region %.1f mm2, centroid %.2f mm off\n", area,
                  r.area_mm2, test::norm3(r.centroid - at));
    }
  }
}

}  // namespace
}  // namespace lamina::reconstruct

namespace lamina::reconstruct {
namespace {

TEST(InspectDegenerate, OnePointCollinearPointsAndPointsOnVerticesGiveFiniteAnswers) {
  const TriangleMesh drawn = test::make_drafted_block(2, 40, 20, 2.0);
  const Nominal nominal(drawn);
  auto finite = [](const RigidTransform& t) {
    return std::all_of(t.m.begin(), t.m.end(), [](double v) { return std::isfinite(v); });
  };
  InspectOptions options;
  options.alignment = Alignment::best_fit;
  options.start = FitStart::placement;
  // One point, 0.05 mm outside a wall.
  {
    const ClosestPoint c = nominal.closest(drawn.vertices[10]);
    InspectionInput input{{{5, {{drawn.vertices[10] + 0.05 * c.normal, 0}}}}, {}};
    InspectOptions none;
    const Inspection result = inspect(nominal, input, none);
    EXPECT_EQ(result.overall.count, 1u);
    EXPECT_NEAR(result.overall.max, 0.05, 1e-9);
    EXPECT_EQ(result.overall.sigma, 0);
    const Inspection fitted = inspect(nominal, input, options);
    EXPECT_TRUE(finite(fitted.transform));
    EXPECT_LE(fitted.fit.constrained, 1);
    EXPECT_NEAR(fitted.overall.max, 0, 1e-6);  // one point: the fit moves it onto the wall
  }
  // Collinear points along one wall edge.
  {
    InspectionLevel line{3, {}};
    for (int i = 0; i <= 20; ++i)
      line.points.push_back({drawn.vertices[0] + (i / 20.0) * (drawn.vertices[1] - drawn.vertices[0]), 0});
    const Inspection fitted = inspect(nominal, InspectionInput{{line}, {}}, options);
    EXPECT_TRUE(finite(fitted.transform));
    EXPECT_LT(fitted.fit.constrained, 6);
    EXPECT_LT(std::abs(fitted.overall.max), 1e-6);
  }
  // Every vertex of the nominal itself: all exactly on it.
  {
    InspectionInput input;
    for (const auto& v : drawn.vertices) input.other.push_back({v, 0});
    const Inspection result = inspect(nominal, input, InspectOptions{});
    EXPECT_LT(std::max(std::abs(result.overall.min), std::abs(result.overall.max)), 1e-9);
    EXPECT_EQ(result.overall.within_tolerance, 1.0);
    EXPECT_TRUE(result.levels.empty());
  }
}

TEST(InspectDegenerate, AnOpenNominalSignsByItsFacesAndSaysSo) {
  // A CAD surface patch: one square, facing +z.
  TriangleMesh patch;
  patch.vertices = {{0, 0, 0}, {10, 0, 0}, {10, 10, 0}, {0, 10, 0}};
  patch.triangles = {{0, 1, 2}, {0, 2, 3}};
  const Nominal nominal(patch, "patch.obj");
  EXPECT_FALSE(nominal.report().closed);
  ASSERT_FALSE(nominal.report().notes.empty());
  EXPECT_NE(nominal.report().notes.back().find("open"), std::string::npos);
  EXPECT_NEAR(nominal.closest({5, 5, 0.2}).signed_distance, 0.2, 1e-12);
  EXPECT_NEAR(nominal.closest({5, 5, -0.2}).signed_distance, -0.2, 1e-12);
  // Beyond its border: the distance to the border, signed by the side.
  EXPECT_NEAR(nominal.closest({12, 5, 0.0}).signed_distance, 2.0, 1e-12);
}

}  // namespace
}  // namespace lamina::reconstruct
