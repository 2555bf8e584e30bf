#include "daemon/planner.hpp"

#include <cmath>
#include <functional>
#include <numbers>

#include <gtest/gtest.h>

#include "daemon/level_assembly.hpp"
#include "reconstruct/geometry.hpp"

namespace lamina::daemon {
namespace {

/// An analytic part in one level plane, in ball-centre space (already grown
/// by the stylus radius): "probe from A toward B returns the first crossing".
struct Oracle {
  std::function<bool(Point2)> in_material;
  drivers::Envelope envelope{{0, 0, 0}, {300, 300, 200}};
  double level_z = 10;
  std::size_t collisions = 0;  ///< travel moves at level height that entered material

  ProbeReport probe(const ProbeMove& move) {
    EXPECT_FALSE(move.travel.empty());
    Vec3 from = move.travel.front();
    for (std::size_t i = 0; i < move.travel.size(); ++i) {
      const Vec3& p = move.travel[i];
      EXPECT_TRUE(envelope.contains(p)) << p.x << "," << p.y << "," << p.z;
      const bool at_level = std::fabs(from.z - level_z) < 1e-9 && std::fabs(p.z - level_z) < 1e-9;
      if (auto t = at_level ? first_crossing(from, p) : std::nullopt) {
        if (i + 1 < move.travel.size()) {
          ++collisions;  // an unguarded leg hit the part
        } else {         // the guarded last leg stops on touch, and says where
          return {ProbeReport::Kind::blocked, {from.x + *t * (p.x - from.x), from.y + *t * (p.y - from.y), level_z}, true};
        }
      }
      from = p;
    }
    EXPECT_TRUE(envelope.contains(move.target));
    const Vec3 start = move.travel.back();
    if (in_material({start.x, start.y})) return {ProbeReport::Kind::blocked, start};
    if (auto t = first_crossing(start, move.target)) {
      return {ProbeReport::Kind::touched,
              {start.x + *t * (move.target.x - start.x), start.y + *t * (move.target.y - start.y), level_z}};
    }
    return {ProbeReport::Kind::missed, move.target};
  }

  std::optional<double> first_crossing(const Vec3& a, const Vec3& b) const {
    const double length = std::hypot(b.x - a.x, b.y - a.y);
    const int steps = std::max(1, static_cast<int>(length / 0.05));
    auto at = [&](double t) { return Point2{a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)}; };
    for (int i = 1; i <= steps; ++i) {
      const double t = static_cast<double>(i) / steps;
      if (!in_material(at(t))) continue;
      double lo = static_cast<double>(i - 1) / steps, hi = t;
      for (int k = 0; k < 40; ++k) {
        const double mid = 0.5 * (lo + hi);
        (in_material(at(mid)) ? hi : lo) = mid;
      }
      return lo;
    }
    return std::nullopt;
  }
};

struct Walk {
  std::size_t probes = 0;
};

template <class Strategy>
Walk run(Strategy& strategy, Oracle& oracle, std::size_t limit = 20000) {
  Walk walk;
  while (auto move = strategy.next()) {
    strategy.report(oracle.probe(*move));
    if (++walk.probes > limit) {
      ADD_FAILURE() << "the strategy does not terminate";
      break;
    }
  }
  return walk;
}

WalkOptions options() {
  WalkOptions o;
  o.envelope = {{0, 0, 0}, {300, 300, 200}};
  o.region_min[0] = o.region_min[1] = 80;
  o.region_max[0] = o.region_max[1] = 220;
  o.clearance_z = 150;
  o.point_spacing = 2;
  o.approach = 3;
  o.search = 3;
  o.retract = 1;
  return o;
}

auto disc(Point2 c, double r) {
  return [=](Point2 p) { return std::hypot(p.x - c.x, p.y - c.y) < r; };
}

double radius_about(const Vec3& p, Point2 c) { return std::hypot(p.x - c.x, p.y - c.y); }

TEST(LevelPositions, BySpacingAndByCount) {
  EXPECT_EQ(level_positions(1, 79, 2.0, std::nullopt).size(), 40u);
  EXPECT_EQ(level_positions(1, 80, 2.0, std::nullopt).back(), 79);
  const auto z = level_positions(0, 10, std::nullopt, 5);
  ASSERT_EQ(z.size(), 5u);
  EXPECT_EQ(z.front(), 0);
  EXPECT_EQ(z[2], 5);
  EXPECT_EQ(z.back(), 10);
}

TEST(LevelPlan, BuildsTheConfiguredLevelsAndRefinesMidwayUpToTheDepth) {
  Config config = parse_config("[scan]\nz_min = 2\nz_max = 10\nspacing = 4\nmax_refine_depth = 2\n", "t.toml");
  auto plan = LevelPlan::make(config);
  ASSERT_TRUE(plan) << plan.error().message;
  ASSERT_EQ(plan->levels().size(), 3u);
  EXPECT_EQ(plan->levels()[1].z, 6);
  const auto a = plan->refine(0, 1);
  ASSERT_TRUE(a);
  EXPECT_EQ(a->z, 4);
  EXPECT_EQ(a->depth, 1);
  EXPECT_FALSE(plan->refine(0, 1));  // no longer neighbours
  const auto b = plan->refine(0, a->id);
  ASSERT_TRUE(b);
  EXPECT_EQ(b->z, 3);
  EXPECT_EQ(b->depth, 2);
  EXPECT_FALSE(plan->refine(0, b->id));  // depth 3 > max 2
  ASSERT_EQ(plan->levels().size(), 5u);
  for (std::size_t i = 1; i < plan->levels().size(); ++i) EXPECT_LT(plan->levels()[i - 1].z, plan->levels()[i].z);
}

TEST(LevelPlan, NoRefinementWhenNotAdaptive) {
  Config config = parse_config("[scan]\nadaptive = false\n", "t.toml");
  auto plan = LevelPlan::make(config);
  ASSERT_TRUE(plan);
  EXPECT_FALSE(plan->refine(0, 1));
}

TEST(LevelPlan, RefusesAPlanWhoseRegionLeavesTheEnvelope) {
  // A tilted sweep: the region's corners on the levels leave the box.
  Config config = parse_config(
      "[scan]\nnormal = [1, 0, 1]\nz_min = 10\nz_max = 200\nregion_min = [-100, 0]\nregion_max = [100, 300]\n",
      "t.toml");
  auto plan = LevelPlan::make(config);
  ASSERT_FALSE(plan);
  EXPECT_EQ(plan.error().code, drivers::DeviceError::outside_envelope);
  EXPECT_NE(plan.error().message.find("plan refused"), std::string::npos);
}

TEST(ContourFollower, FollowsACircleFromOutsideUntilItCloses) {
  Oracle oracle{disc({150, 150}, 31)};
  ContourFollower follower(10, options());
  run(follower, oracle);
  ASSERT_EQ(follower.contours().size(), 1u);
  const auto& hits = follower.contours()[0];
  const double expected = 2 * std::numbers::pi * 31 / 2;
  EXPECT_NEAR(static_cast<double>(hits.size()), expected, 0.1 * expected);
  for (const auto& h : hits) {
    EXPECT_NEAR(radius_about(h.position, {150, 150}), 31, 1e-3);
    EXPECT_EQ(h.position.z, 10);
  }
  EXPECT_EQ(follower.open_contours(), 0u);
  EXPECT_EQ(oracle.collisions, 0u);
  const auto level = assemble_level(follower.hits(), 10, PlaneFrame{}, {2, 3, 0, 3, true});
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_EQ(level.gaps, 0u);
  EXPECT_NEAR(std::fabs(reconstruct::signed_area(level.contours[0].points)), std::numbers::pi * 31 * 31, 0.01 * 3019);
}

TEST(ContourFollower, FindsTwoSeparateBodies) {
  const auto a = disc({120, 150}, 15), b = disc({185, 150}, 15);
  Oracle oracle{[=](Point2 p) { return a(p) || b(p); }};
  ContourFollower follower(10, options());
  run(follower, oracle);
  ASSERT_EQ(follower.contours().size(), 2u);
  for (const auto& c : follower.contours()) EXPECT_GT(c.size(), 30u);
  EXPECT_EQ(oracle.collisions, 0u);
}

TEST(ContourFollower, FollowsARoundedBoxAroundItsConvexCorners) {
  // A 40 x 40 box grown by a 1 mm ball.
  Oracle oracle{[](Point2 p) {
    const double dx = std::max(std::fabs(p.x - 150) - 20, 0.0), dy = std::max(std::fabs(p.y - 150) - 20, 0.0);
    return std::hypot(dx, dy) < 1;
  }};
  ContourFollower follower(10, options());
  run(follower, oracle);
  ASSERT_EQ(follower.contours().size(), 1u);
  const auto level = assemble_level(follower.hits(), 10, PlaneFrame{}, {2, 3, 0, 3, true});
  ASSERT_EQ(level.contours.size(), 1u);
  const double area = std::fabs(reconstruct::signed_area(level.contours[0].points));
  EXPECT_NEAR(area, 42 * 42 - (4 - std::numbers::pi), 0.03 * 42 * 42);
}

TEST(ContourFollower, TorusSectionHoleIsSeededFromAboveAndFromTheLevelBelow) {
  // A lying torus cut near its middle: an annulus 28 < r < 52 about (150, 150).
  auto annulus = [](Point2 p) {
    const double r = std::hypot(p.x - 150, p.y - 150);
    return r > 28 && r < 52;
  };
  {
    // Not from the border: found by the descent at the outer contour's
    // centroid, which is in the hole.
    Oracle oracle{annulus};
    ContourFollower follower(10, options());
    run(follower, oracle);
    ASSERT_EQ(follower.contours().size(), 2u);
    for (const auto& h : follower.contours()[1]) EXPECT_NEAR(radius_about(h.position, {150, 150}), 28, 1e-3);
    EXPECT_EQ(oracle.collisions, 0u);
  }
  // The level below saw the hole at r = 29.
  std::vector<Point2> hole_below;
  for (int i = 0; i < 90; ++i)
    hole_below.push_back({150 + 29 * std::cos(i * std::numbers::pi / 45), 150 + 29 * std::sin(i * std::numbers::pi / 45)});
  Oracle oracle{annulus};
  ContourFollower follower(10, options(), {hole_below});
  run(follower, oracle);
  ASSERT_EQ(follower.contours().size(), 2u);
  for (const auto& h : follower.contours()[1]) EXPECT_NEAR(radius_about(h.position, {150, 150}), 28, 1e-3);
  EXPECT_EQ(follower.open_contours(), 0u);
  EXPECT_EQ(oracle.collisions, 0u);
  const auto level = assemble_level(follower.hits(), 10, PlaneFrame{}, {2, 3, 0, 3, true});
  EXPECT_EQ(level.contours.size(), 2u);
}

TEST(ContourFollower, FollowsAPlusShapeIntoItsConcaveCorners) {
  // Two 60 x 20 bars crossing at (150, 150), grown by a 1 mm ball.
  auto bar = [](Point2 p, double hx, double hy) {
    const double dx = std::max(std::fabs(p.x - 150) - hx, 0.0), dy = std::max(std::fabs(p.y - 150) - hy, 0.0);
    return std::hypot(dx, dy) < 1;
  };
  Oracle oracle{[&](Point2 p) { return bar(p, 30, 10) || bar(p, 10, 30); }};
  ContourFollower follower(10, options());
  run(follower, oracle);
  ASSERT_EQ(follower.contours().size(), 1u);
  EXPECT_EQ(follower.open_contours(), 0u);
  const auto level = assemble_level(follower.hits(), 10, PlaneFrame{}, {2, 3, 0, 3, true});
  ASSERT_EQ(level.contours.size(), 1u);
  // Plus of area 2000 and perimeter 240 grown by 1 mm: about 2000 + 240 + pi.
  EXPECT_NEAR(std::fabs(reconstruct::signed_area(level.contours[0].points)), 2243, 0.03 * 2243);
  EXPECT_EQ(oracle.collisions, 0u);
}

TEST(ContourFollower, FollowsASlotNarrowerThanItsApproach) {
  // A 60 x 40 block with a slot 6 mm wide cut 30 mm in from its right side,
  // grown by a 1 mm ball: 4 mm of room for the ball centre in the slot,
  // less than the 5 mm approach. Starting each probe 5 mm out puts the
  // start beyond the slot's far wall; the guarded leg meets that wall and
  // the follower starts nearer instead of cutting across the slot's mouth.
  auto material = [](Point2 p) {
    const double dx = std::max({120 - p.x, p.x - 180, 0.0}), dy = std::max({130 - p.y, p.y - 170, 0.0});
    const bool in_block = std::hypot(dx, dy) < 1;
    const bool in_slot = p.x > 151 && p.y > 148 && p.y < 152;
    return in_block && !in_slot;
  };
  Oracle oracle{material};
  auto o = options();
  o.approach = 5;
  o.retract = 1;
  ContourFollower follower(10, o);
  run(follower, oracle);
  ASSERT_EQ(follower.contours().size(), 1u);
  EXPECT_EQ(follower.open_contours(), 0u);
  const auto level = assemble_level(follower.hits(), 10, PlaneFrame{}, {2, 3, 0, 3, true});
  ASSERT_EQ(level.contours.size(), 1u);
  // Grown block 62 x 42 less its rounded corners, less the slot's 30 x 4:
  // 2603 - 120 = 2483. Across the mouth it would be 2603.
  EXPECT_NEAR(std::fabs(reconstruct::signed_area(level.contours[0].points)), 2483, 40);
  // Hits on both walls deep in the slot.
  int upper = 0, lower = 0;
  for (const auto& hit : follower.hits()) {
    if (hit.position.x < 160 || hit.position.x > 175) continue;
    upper += std::fabs(hit.position.y - 152) < 0.05;
    lower += std::fabs(hit.position.y - 148) < 0.05;
  }
  EXPECT_GE(upper, 5);
  EXPECT_GE(lower, 5);
  EXPECT_EQ(oracle.collisions, 0u);
}

TEST(ContourFollower, FindsABodyHiddenFromEverySeedLine) {
  // A small disc at the centre with four discs around it: every seed line
  // that would reach the centre meets one of the four first, from both
  // ends (as strands of a knot hide one another). The follower comes down
  // in the gap between two known contours and finds the fifth.
  auto five = [](Point2 p) {
    return disc({150, 150}, 5)(p) || disc({130, 150}, 6)(p) || disc({170, 150}, 6)(p) || disc({150, 130}, 6)(p) ||
           disc({150, 170}, 6)(p);
  };
  Oracle oracle{five};
  ContourFollower follower(10, options());
  run(follower, oracle);
  ASSERT_EQ(follower.contours().size(), 5u);
  EXPECT_EQ(follower.open_contours(), 0u);
  bool centre = false;
  for (const auto& contour : follower.contours())
    centre = centre || std::fabs(radius_about(contour.front().position, {150, 150}) - 5) < 0.05;
  EXPECT_TRUE(centre);
  EXPECT_EQ(oracle.collisions, 0u);
}

TEST(ContourFollower, AnEmptyLevelEndsAfterTheSeedLines) {
  Oracle oracle{[](Point2) { return false; }};
  ContourFollower follower(10, options());
  const Walk walk = run(follower, oracle);
  EXPECT_TRUE(follower.contours().empty());
  EXPECT_EQ(walk.probes, 20u);  // 5 lines from each of 4 sides
}

TEST(ContourFollower, NeverProposesAMoveOutsideTheEnvelope) {
  // The part touches the envelope's edge: steps that would leave it are skipped.
  WalkOptions o = options();
  o.region_min[0] = 0, o.region_min[1] = 80;
  o.region_max[0] = 150, o.region_max[1] = 220;
  Oracle oracle{disc({10, 150}, 30)};  // the oracle checks every waypoint and target
  ContourFollower follower(10, o);
  run(follower, oracle);
  EXPECT_GE(follower.contours().size(), 1u);
  EXPECT_GT(follower.skipped_moves(), 0u);
}

TEST(RadialSweep, OneHitPerRayOnAStarShapedPart) {
  auto ellipse = [](Point2 p) { return std::pow((p.x - 150) / 40, 2) + std::pow((p.y - 150) / 25, 2) < 1; };
  Oracle oracle{ellipse};
  RadialSweep sweep(10, options());
  const Walk walk = run(sweep, oracle);
  EXPECT_EQ(sweep.hits().size(), walk.probes);
  for (const auto& h : sweep.hits())
    EXPECT_NEAR(std::pow((h.position.x - 150) / 40, 2) + std::pow((h.position.y - 150) / 25, 2), 1, 1e-3);
  const auto level = assemble_level(sweep.hits(), 10, PlaneFrame{}, {2, 3, 0, 3, true});
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_NEAR(std::fabs(reconstruct::signed_area(level.contours[0].points)), std::numbers::pi * 40 * 25, 0.02 * 3142);
}

AssembledLevel traced_circle(int skip_from, int skip_count) {
  std::vector<LevelHit> hits;
  for (int i = 0; i < 94; ++i) {
    if (i >= skip_from && i < skip_from + skip_count) continue;
    const double a = 2 * std::numbers::pi * i / 94;
    hits.push_back({{30 * std::cos(a), 30 * std::sin(a), 0}, {}});
  }
  return assemble_level(hits, 0, PlaneFrame{}, {2, 3, 0, 3, false});
}

TEST(TraceCoverage, AsksAgainWhereTheTraceIsThin) {
  TraceCoverage trace(12, 2, 3);
  auto first = trace.next();
  ASSERT_TRUE(first);
  EXPECT_TRUE(first->thin.empty());
  EXPECT_EQ(first->z, 12);
  trace.traced(traced_circle(20, 6));  // ~12 mm without points
  auto second = trace.next();
  ASSERT_TRUE(second);
  ASSERT_EQ(second->thin.size(), 1u);
  EXPECT_NEAR(second->thin[0].length, 2 * 30 * std::sin(7 * std::numbers::pi / 94), 1e-9);
  EXPECT_EQ(second->attempt, 2);
  trace.traced(traced_circle(0, 0));
  EXPECT_TRUE(trace.accepted());
  EXPECT_FALSE(trace.next());
}

TEST(TraceCoverage, AnEmptyTraceIsThinAndTheRequestsAreBounded) {
  TraceCoverage trace(5, 2, 3, 2);
  trace.traced(AssembledLevel{});
  ASSERT_TRUE(trace.next());
  EXPECT_EQ(trace.next()->thin.size(), 1u);
  trace.traced(AssembledLevel{});
  EXPECT_FALSE(trace.next());
  EXPECT_FALSE(trace.accepted());
}

}  // namespace
}  // namespace lamina::daemon
