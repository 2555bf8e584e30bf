// The live inspection: levels arriving one by one, as a scan gives them.
#include "reconstruct/inspector.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <numbers>
#include <random>
#include <thread>

#include "tests/reconstruct/inspection_parts.hpp"

namespace lamina::reconstruct {
namespace {

using test::operator-;
using test::operator*;
using test::operator+;

Point3 centre_of(const Box3& b) { return 0.5 * (b.min + b.max); }

struct Moved {
  std::shared_ptr<const Nominal> nominal;
  RigidTransform motion;
  std::vector<InspectionLevel> levels;
};

Moved moved_blob(unsigned seed, double shift_mm, double tilt_deg) {
  const TriangleMesh drawn = test::make_blob(seed, 60, 4);
  Moved m{std::make_shared<const Nominal>(drawn), {}, {}};
  std::mt19937 random(seed);
  m.motion = test::random_motion(random, centre_of(m.nominal->bounds()), shift_mm, tilt_deg);
  const TriangleMesh part = test::transformed(drawn, m.motion);
  Box3 box;
  for (const auto& v : part.vertices) box.add(v);
  m.levels = test::scan_levels(part, box.min.z + 0.5, box.max.z, 1.5, 1.0, 0.002, random);
  return m;
}

TEST(Inspector, LevelByLevelTheBestFitFindsThePartAndSettlesWhereTheOfflineFitDoes) {
  const Moved m = moved_blob(4, 1.0, 0.5);
  InspectorOptions options;
  options.alignment = Alignment::best_fit;
  options.coverage_radius_mm = 1.5;
  Inspector inspector(m.nominal, options);
  const Point3 centre = centre_of(m.nominal->bounds());
  double error_at_half = 0;
  for (std::size_t i = 0; i < m.levels.size(); ++i) {
    inspector.add_level(m.levels[i].z, m.levels[i].points);
    if (i == m.levels.size() / 2) error_at_half = test::norm3((inspector.transform() * m.motion).apply(centre) - centre);
  }
  // Halfway through the live fit is already within a few micrometres.
  EXPECT_LT(error_at_half, 0.005);
  const RigidTransform live = inspector.transform() * m.motion;
  EXPECT_LT(test::norm3(live.apply(centre) - centre), 0.005);
  inspector.settle();
  const Inspection settled = inspector.inspection();
  const RigidTransform left = settled.transform * m.motion;
  EXPECT_LT(test::norm3(left.apply(centre) - centre), 0.02);
  EXPECT_LT(left.rotation_angle() * 180 / std::numbers::pi, 0.01);
  EXPECT_TRUE(settled.fit.converged);
  EXPECT_GT(settled.fit.iterations, static_cast<int>(m.levels.size()));  // a step per level, then the settling
  EXPECT_EQ(settled.levels.size(), m.levels.size());
  EXPECT_NEAR(settled.overall.sigma, 0.002, 0.0004);
  // Offline, on the same points: the same figures.
  InspectOptions offline;
  offline.alignment = Alignment::best_fit;
  offline.start = FitStart::placement;
  offline.coverage_radius_mm = 1.5;
  const Inspection reference = inspect(*m.nominal, {m.levels, {}}, offline);
  EXPECT_NEAR(settled.overall.rms, reference.overall.rms, 1e-5);
  EXPECT_NEAR(settled.overall.mean, reference.overall.mean, 1e-5);
  EXPECT_LT((settled.transform * reference.transform.inverse())
                .displacement_bound(m.nominal->bounds().min, m.nominal->bounds().max),
            0.002);
  EXPECT_NEAR(settled.coverage.not_measured_area_mm2, reference.coverage.not_measured_area_mm2,
              0.02 * reference.coverage.not_measured_area_mm2 + 1);
  std::printf("[ figures  ] %zu levels, %zu hits: live error %.4f mm at half, %.4f mm at the end; settled %.5f mm, "
              "%.5f deg after %d steps\n",
              m.levels.size(), settled.overall.count, error_at_half, test::norm3(live.apply(centre) - centre),
              test::norm3(left.apply(centre) - centre), left.rotation_angle() * 180 / std::numbers::pi,
              settled.fit.iterations);
}

TEST(Inspector, WithoutAlignmentEachLevelIsFinalAtOnce) {
  const Moved m = moved_blob(6, 0.05, 0);
  Inspector inspector(m.nominal, {});
  double max = -1;
  for (const auto& level : m.levels) max = std::max(max, inspector.add_level(level.z, level.points).max);
  const Inspection result = inspector.inspection();
  EXPECT_EQ(result.transform.m, RigidTransform{}.m);
  EXPECT_EQ(result.fit.iterations, 0);
  EXPECT_DOUBLE_EQ(result.overall.max, max);
  // The 0.05 mm shift shows as deviation of up to 0.05 either way.
  EXPECT_NEAR(result.overall.max, 0.05, 0.01);
  EXPECT_NEAR(result.overall.min, -0.05, 0.01);
  EXPECT_TRUE(result.warnings.empty());
}

TEST(Inspector, AFirstLevelAwayFromTheNominalIsRefused) {
  const Moved m = moved_blob(7, 0, 0);
  Inspector inspector(m.nominal, {});
  std::vector<ProbePoint> far = m.levels[5].points;
  for (auto& p : far) p.position = p.position + Point3{200, 0, 0};
  EXPECT_THROW(inspector.add_level(5, far), InspectionError);
  EXPECT_EQ(inspector.levels(), 0u);
  EXPECT_NO_THROW(inspector.add_level(m.levels[5].z, m.levels[5].points));
}

TEST(Inspector, ReadersWhileTheScanWritesSeeWholeLevels) {
  const Moved m = moved_blob(8, 0.5, 0.2);
  InspectorOptions options;
  options.alignment = Alignment::best_fit;
  Inspector inspector(m.nominal, options);
  std::atomic<bool> done{false};
  std::atomic<int> reads{0};
  std::thread reader([&] {
    while (!done) {
      const Inspection snapshot = inspector.inspection();
      std::size_t points = 0;
      for (const auto& level : snapshot.levels) {
        EXPECT_EQ(level.points.size(), level.stats.count);
        points += level.points.size();
      }
      EXPECT_EQ(points, snapshot.overall.count);
      ++reads;
    }
  });
  for (const auto& level : m.levels) inspector.add_level(level.z, level.points);
  inspector.settle();
  done = true;
  reader.join();
  EXPECT_GT(reads.load(), 0);
  EXPECT_EQ(inspector.inspection().levels.size(), m.levels.size());
}

}  // namespace
}  // namespace lamina::reconstruct
