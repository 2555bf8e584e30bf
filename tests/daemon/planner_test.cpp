// The planner against a table in one process: an analytic part in
// ball-centre space (already grown by the stylus radius), whose section may
// change with height, and a machine that runs the walk's steps the way the
// session does: plain legs must never meet the part (counted as collisions),
// guarded legs stop at the first contact and back off, probes start free
// (else counted as refusals) and stop at the first contact.
#include "daemon/planner.hpp"

#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <numbers>

#include <gtest/gtest.h>

#include "daemon/level_assembly.hpp"
#include "daemon/level_walk.hpp"
#include "daemon/plane_geometry.hpp"
#include "daemon/survey.hpp"
#include "reconstruct/contour.hpp"
#include "reconstruct/geometry.hpp"

namespace lamina::daemon {
namespace {

using plane::distance;

struct Table {
  /// Material (ball-centre space) at plane point p and height z.
  std::function<bool(Point2, double)> material;
  drivers::Envelope envelope{{0, 0, 0}, {300, 300, 200}};
  double clearance = 150;
  double retract = 1;
  Vec3 at{150, 150, 150};
  std::size_t collisions = 0, refusals = 0, outside = 0, degenerate = 0, steps = 0, touches = 0, misses = 0;
  std::size_t guarded_stops = 0, blocked_escapes = 0;
  double guarded_mm = 0, plain_mm = 0, probe_mm = 0;

  bool solid(const Vec3& p) const { return p.z < clearance - 1e-9 && material({p.x, p.y}, p.z); }
  static double length(const Vec3& a, const Vec3& b) { return std::hypot(b.x - a.x, b.y - a.y, b.z - a.z); }
  static Vec3 lerp(const Vec3& a, const Vec3& b, double t) {
    return {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.z + t * (b.z - a.z)};
  }
  /// Fraction of a -> b at the first contact, if any.
  std::optional<double> first_contact(const Vec3& a, const Vec3& b) const {
    const int n = std::max(1, static_cast<int>(length(a, b) / 0.05));
    for (int i = 1; i <= n; ++i) {
      const double t = static_cast<double>(i) / n;
      if (!solid(lerp(a, b, t))) continue;
      double lo = static_cast<double>(i - 1) / n, hi = t;
      for (int k = 0; k < 50; ++k) {
        const double mid = 0.5 * (lo + hi);
        (solid(lerp(a, b, mid)) ? hi : lo) = mid;
      }
      return lo;
    }
    return std::nullopt;
  }

  StepReport run(const Step& step) {
    ++steps;
    for (std::size_t i = 0; i < step.travel.size(); ++i) {
      const Leg& leg = step.travel[i];
      Vec3 to = leg.to;
      if (leg.kind == Leg::Kind::escape) to = {at.x, at.y, clearance};
      if (!envelope.contains(to)) ++outside;
      if (length(at, to) < 1e-9) continue;
      const auto t = first_contact(at, to);
      switch (leg.kind) {
        case Leg::Kind::escape:
          if (t) ++blocked_escapes;  // the session would go back along the trail; the walks should not need it
          at = to;
          break;
        case Leg::Kind::plain:
          if (t) ++collisions;
          plain_mm += length(at, to);
          at = to;
          break;
        case Leg::Kind::guarded:
          if (t) {
            ++guarded_stops;
            const Vec3 c = lerp(at, to, *t);
            const double d = length(at, c);
            guarded_mm += d;
            const Vec3 back = leg.backoff > 0 && leg.backoff < d ? lerp(c, at, leg.backoff / d) : at;
            at = back;
            return {StepReport::Kind::blocked, i, c, back};
          }
          guarded_mm += length(at, to);
          at = to;
          break;
      }
    }
    if (!step.probe) return {StepReport::Kind::done, step.travel.size(), {}, at};
    if (length(at, *step.probe) < 1e-3) ++degenerate;
    if (solid(at)) {
      ++refusals;
      return {StepReport::Kind::refused, step.travel.size(), {}, at};
    }
    const Vec3 start = at;
    if (const auto t = first_contact(at, *step.probe)) {
      ++touches;
      const Vec3 c = lerp(at, *step.probe, *t);
      const double d = length(start, c);
      probe_mm += d;
      at = lerp(c, start, std::min(1.0, std::min(retract, d) / std::max(d, 1e-12)));
      return {StepReport::Kind::touched, step.travel.size(), c, at};
    }
    ++misses;
    probe_mm += length(at, *step.probe);
    at = *step.probe;
    return {StepReport::Kind::missed, step.travel.size(), {}, at};
  }

  void expect_clean() const {
    EXPECT_EQ(collisions, 0u) << "plain moves met the part";
    EXPECT_EQ(refusals, 0u) << "probes started in contact";
    EXPECT_EQ(outside, 0u) << "moves left the envelope";
    EXPECT_EQ(degenerate, 0u) << "zero-length probes";
    EXPECT_EQ(blocked_escapes, 0u);
  }
};

std::string describe(const LevelWalk& w) {
  std::string text;
  for (const auto& c : w.contours()) {
    char line[200];
    std::snprintf(line, sizeof line, "\n  %s contour by %s: %zu points%s, from (%.2f, %.2f) to (%.2f, %.2f)",
                  c.hole ? "hole" : "outer", c.found_by.c_str(), c.points.size(), c.closed ? ", closed" : ", open",
                  c.points.front().x, c.points.front().y, c.points.back().x, c.points.back().y);
    text += line;
  }
  return text + "\n" + w.search_report().dump();
}

template <class Walk>
std::size_t walk(Walk& w, Table& table, std::size_t limit = 40000) {
  std::size_t steps = 0;
  while (auto step = w.next()) {
    w.report(table.run(*step));
    if (++steps > limit) {
      ADD_FAILURE() << "the walk does not end";
      break;
    }
  }
  return steps;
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
  o.stylus_radius = 1;
  o.min_feature = 6;
  o.level_spacing = 2;
  return o;
}

auto disc(Point2 c, double r) {
  return [=](Point2 p, double) { return std::hypot(p.x - c.x, p.y - c.y) < r; };
}

double radius_about(Point2 p, Point2 c) { return distance(p, c); }

/// A level walk at z = 10 starting at clearance above the region's corner.
LevelWalk level_walk(const WalkOptions& o, std::vector<LevelPrediction> nearby = {}, SearchMap* map = nullptr) {
  WalkContext context;
  context.z = 10;
  context.at = {o.region_min[0], o.region_min[1], o.clearance_z};
  context.nearby = std::move(nearby);
  context.map = map;
  return LevelWalk(o, context);
}

std::vector<Point2> circle(Point2 c, double r, int n = 64) {
  std::vector<Point2> points;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * std::numbers::pi * i / n;
    points.push_back({c.x + r * std::cos(a), c.y + r * std::sin(a)});
  }
  return points;
}

/// A certified fence around `c` of radius `r` (as a survey would leave it).
SearchMap fenced(Point2 c, double r) {
  SearchMap map(2.8);
  Fence f;
  f.centre = c;
  for (auto& radius : f.radius) radius = r;
  f.certified = true;
  map.fences.push_back(f);
  map.surveyed = true;
  return map;
}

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

TEST(LevelWalk, FindsACircleWhereverItIsInTheRegion) {
  for (Point2 c : {Point2{150, 150}, Point2{96, 96}, Point2{205, 150}, Point2{150, 83}}) {
    SCOPED_TRACE(testing::Message() << "circle at " << c.x << ", " << c.y);
    Table table{disc(c, 15)};
    auto w = level_walk(options());
    walk(w, table);
    table.expect_clean();
    ASSERT_EQ(w.contours().size(), 1u);
    const auto& found = w.contours()[0];
    EXPECT_TRUE(found.closed);
    EXPECT_EQ(found.found_by, "search");
    EXPECT_GT(found.points.size(), 35u);
    for (const auto& p : found.points) EXPECT_NEAR(radius_about(p, c), 15, 1e-3);
  }
}

TEST(LevelWalk, FindsEverySeparateBodyOfMinFeatureWidth) {
  // Three pieces 6 mm across (8 in ball-centre space), anywhere.
  const std::vector<Point2> centres{{100, 190}, {171, 97}, {213, 212}};
  Table table{[&](Point2 p, double) {
    for (const auto& c : centres)
      if (distance(p, c) < 4) return true;
    return false;
  }};
  auto w = level_walk(options());
  walk(w, table);
  table.expect_clean();
  ASSERT_EQ(w.contours().size(), 3u);
  for (const auto& found : w.contours()) EXPECT_TRUE(found.closed);
  EXPECT_EQ(w.search_report()["found_by_search"], 3u);
}

TEST(LevelWalk, FollowsConvexAndConcaveCornersAndANarrowSlot) {
  // A plus sign (concave corners), and a block with a 3 mm slot cut into it.
  auto plus = [](Point2 p, double) {
    const double dx = std::abs(p.x - 130), dy = std::abs(p.y - 150);
    return (dx < 6 && dy < 18) || (dx < 18 && dy < 6);
  };
  auto slotted = [](Point2 p, double) {
    const bool block = p.x > 170 && p.x < 200 && p.y > 135 && p.y < 165;
    const bool slot = p.x > 170 && p.x < 190 && std::abs(p.y - 150) < 1.5;
    return block && !slot;
  };
  Table table{[&](Point2 p, double z) { return plus(p, z) || slotted(p, z); }};
  auto w = level_walk(options());
  walk(w, table);
  table.expect_clean();
  ASSERT_EQ(w.contours().size(), 2u) << describe(w);
  for (const auto& found : w.contours()) {
    EXPECT_TRUE(found.closed);
    // Every point on the part's boundary: free there, material just past it.
    for (std::size_t i = 0; i < found.points.size(); ++i) {
      const Point2 p = found.points[i], d = found.directions[i];
      EXPECT_FALSE(table.solid({p.x, p.y, 10}));
      EXPECT_TRUE(table.solid({p.x + 0.01 * d.x, p.y + 0.01 * d.y, 10}));
    }
  }
}

TEST(LevelWalk, SeeksThePredictedContourWhereItGrew) {
  const Point2 c{150, 150};
  Table table{disc(c, 24)};
  LevelPrediction below{8, {{circle(c, 20), false}}, Point2{170, 150}};
  SearchMap map = fenced(c, 40);
  auto w = level_walk(options(), {below}, &map);
  walk(w, table);
  table.expect_clean();
  ASSERT_EQ(w.contours().size(), 1u);
  EXPECT_EQ(w.contours()[0].found_by, "prediction");
  EXPECT_TRUE(w.contours()[0].closed);
  EXPECT_EQ(w.search_report()["searched"], "fences");
  EXPECT_EQ(w.search_report()["found_by_search"], 0u);
}

TEST(LevelWalk, FindsAPieceBornBetweenLevelsInsideTheFence) {
  const Point2 c{150, 150}, born{150, 122};
  Table table{[&](Point2 p, double) { return distance(p, c) < 15 || distance(p, born) < 4; }};
  LevelPrediction below{8, {{circle(c, 15), false}}, Point2{165, 150}};
  SearchMap map = fenced(c, 40);
  auto w = level_walk(options(), {below}, &map);
  walk(w, table);
  table.expect_clean();
  ASSERT_EQ(w.contours().size(), 2u);
  EXPECT_EQ(w.search_report()["found_by_search"], 1u);
}

TEST(LevelWalk, FindsBothPiecesOfAContourThatSplit) {
  // Below: one peanut; here: two discs (a branch between the levels).
  const Point2 a{135, 150}, b{165, 150};
  Table table{[&](Point2 p, double) { return distance(p, a) < 10 || distance(p, b) < 10; }};
  std::vector<Point2> peanut;
  for (int i = 0; i < 80; ++i) {
    const double t = 2 * std::numbers::pi * i / 80;
    peanut.push_back({150 + 28 * std::cos(t), 150 + 12 * std::sin(t) * (0.6 + 0.4 * std::abs(std::cos(t)))});
  }
  LevelPrediction below{8, {{peanut, false}}, Point2{178, 150}};
  SearchMap map = fenced({150, 150}, 45);
  auto w = level_walk(options(), {below}, &map);
  walk(w, table);
  table.expect_clean();
  ASSERT_EQ(w.contours().size(), 2u);
  for (const auto& found : w.contours()) EXPECT_TRUE(found.closed);
}

TEST(LevelWalk, FollowsAPredictedHoleFromInside) {
  // A lying torus's section: an annulus 10..30 about (150, 150), open from above.
  const Point2 c{150, 150};
  Table table{[&](Point2 p, double) {
    const double r = distance(p, c);
    return r > 10 && r < 30;
  }};
  LevelPrediction below{8, {{circle(c, 29), false}, {circle(c, 11), true}}, Point2{179, 150}};
  SearchMap map = fenced(c, 45);
  auto w = level_walk(options(), {below}, &map);
  walk(w, table);
  table.expect_clean();
  ASSERT_EQ(w.contours().size(), 2u);
  std::size_t holes = 0;
  for (const auto& found : w.contours()) {
    EXPECT_TRUE(found.closed);
    if (found.hole) {
      ++holes;
      for (const auto& p : found.points) EXPECT_NEAR(radius_about(p, c), 10, 1e-3);
    }
  }
  EXPECT_EQ(holes, 1u);
}

TEST(LevelWalk, FindsAHoleNoPredictionGaveFromAbove) {
  // A block with a 6 mm hole (4 mm in ball-centre space) off its centre.
  const Point2 hole{158, 143};
  Table table{[&](Point2 p, double) {
    return std::abs(p.x - 150) < 20 && std::abs(p.y - 150) < 20 && distance(p, hole) > 2;
  }};
  LevelPrediction below{8, {{{{130, 130}, {170, 130}, {170, 170}, {130, 170}}, false}}, Point2{170, 150}};
  SearchMap map = fenced({150, 150}, 45);
  auto w = level_walk(options(), {below}, &map);
  walk(w, table);
  table.expect_clean();
  ASSERT_EQ(w.contours().size(), 2u) << describe(w);
  bool found_hole = false;
  for (const auto& found : w.contours())
    if (found.hole) {
      found_hole = true;
      EXPECT_EQ(found.found_by, "hole search");
      for (const auto& p : found.points) EXPECT_NEAR(radius_about(p, hole), 2, 1e-3);
    }
  EXPECT_TRUE(found_hole);
  EXPECT_GT(map.columns(), 0u);  // the columns come down once; the next level reuses them
}

TEST(LevelWalk, ATraceRoundAHoleNarrowerThanTwoSpacingsClosesAfterOneLap) {
  // Holes 2.5 and 1.6 mm across in ball-centre space (4.5 and 3.6 mm
  // drilled, a 2 mm ball), each in a block, each predicted from below, each
  // block turned: the trace never gets two spacings from its first point, so
  // it must close on having gone round, not lap on (a contour of laps crosses
  // itself, and the skin refuses the level).
  for (double radius : {1.25, 0.8})
    for (double degrees : {0.0, 37.0}) {
      SCOPED_TRACE("hole radius " + std::to_string(radius) + ", block turned " + std::to_string(degrees));
      const Point2 c{150, 150};
      const double turn = degrees * std::numbers::pi / 180;
      auto block_corner = [&](double x, double y) {
        return Point2{c.x + std::cos(turn) * x - std::sin(turn) * y, c.y + std::sin(turn) * x + std::cos(turn) * y};
      };
      Table table{[&](Point2 p, double) {
        const Point2 d{p.x - c.x, p.y - c.y};
        const double x = std::cos(turn) * d.x + std::sin(turn) * d.y, y = -std::sin(turn) * d.x + std::cos(turn) * d.y;
        return std::abs(x) < 20 && std::abs(y) < 20 && distance(p, c) > radius;
      }};
      LevelPrediction below{
          8,
          {{{block_corner(-20, -20), block_corner(20, -20), block_corner(20, 20), block_corner(-20, 20)}, false},
           {circle(c, radius, 12), true}},
          block_corner(20, 0)};
      SearchMap map = fenced(c, 45);
      auto w = level_walk(options(), {below}, &map);
      walk(w, table);
      table.expect_clean();
      ASSERT_EQ(w.contours().size(), 2u) << describe(w);
      std::vector<LevelHit> hits;
      for (const auto& found : w.contours()) {
        EXPECT_TRUE(found.closed);
        if (found.hole) {
          // One lap: no more hits than the circumference at half a spacing.
          EXPECT_LE(found.points.size(), 2 * std::numbers::pi * radius / (0.5 * 2) + 2) << describe(w);
          for (const auto& p : found.points) EXPECT_NEAR(distance(p, c), radius, 1e-3);
        }
        for (std::size_t i = 0; i < found.points.size(); ++i)
          hits.push_back({{found.points[i].x, found.points[i].y, 10},
                          {found.directions[i].x, found.directions[i].y, 0}});
      }
      AssemblyOptions assembly;
      assembly.point_spacing = 2;
      assembly.ordered = true;
      const auto level = assemble_level(hits, 10, PlaneFrame{}, assembly);
      const auto clean = reconstruct::clean_level(level.raw());
      EXPECT_TRUE(clean) << clean.error().message;
    }
}

TEST(LevelWalk, NeverLeavesTheEnvelope) {
  // A part against the envelope's edge: the walk clips, never commands outside.
  WalkOptions o = options();
  o.envelope = {{0, 0, 0}, {200, 300, 200}};
  o.region_max[0] = 200;
  Table table{disc({196, 150}, 12)};
  table.envelope = o.envelope;
  auto w = level_walk(o);
  walk(w, table);
  table.expect_clean();
  ASSERT_GE(w.contours().size(), 1u) << describe(w);
}

TEST(LevelWalk, ShortensTheApproachWhereTheContourPredictsWell) {
  const Point2 c{150, 150};
  Table table{disc(c, 40)};
  WalkOptions o = options();
  o.approach = 5;
  std::size_t short_probes = 0, probes = 0;
  SearchMap map = fenced(c, 60);
  auto w = level_walk(o, {{8, {{circle(c, 40), false}}, Point2{190, 150}}}, &map);
  while (auto step = w.next()) {
    if (step->probe) {
      ++probes;
      if (step->approach < 1.0) ++short_probes;
    }
    w.report(table.run(*step));
  }
  table.expect_clean();
  EXPECT_GT(short_probes, probes / 2) << short_probes << " of " << probes;
}

TEST(LevelWalk, CurvatureSpacingStepsFartherWhereTheContourIsStraighter) {
  const Point2 c{150, 150};
  std::size_t points[2] = {0, 0};
  for (bool curvature : {false, true}) {
    WalkOptions o = options();
    o.curvature_spacing = curvature;
    Table table{disc(c, 40)};
    SearchMap map = fenced(c, 60);
    auto w = level_walk(o, {{8, {{circle(c, 40), false}}, Point2{190, 150}}}, &map);
    walk(w, table);
    table.expect_clean();
    ASSERT_EQ(w.contours().size(), 1u);
    EXPECT_TRUE(w.contours()[0].closed);
    points[curvature] = w.contours()[0].points.size();
  }
  EXPECT_NEAR(static_cast<double>(points[0]), 2 * std::numbers::pi * 40 / 2, 8);
  EXPECT_LT(points[1], 0.7 * static_cast<double>(points[0]));
}

TEST(Survey, GrowsTheFencePastAnOverhangAndCertifiesIt) {
  // A mushroom: a stem of radius 10 up to z = 20, a cap of radius 30 above.
  const Point2 c{150, 150};
  Table table{[&](Point2 p, double z) { return z < 20 ? distance(p, c) < 10 : distance(p, c) < 30 && z < 30; }};
  SearchMap map(2.8);
  WalkOptions o = options();
  Survey survey(o, {circle(c, 10)}, 2, 28, {80, 80, 150}, map);
  std::size_t steps = 0;
  while (auto step = survey.next()) {
    survey.report(table.run(*step));
    ASSERT_LT(++steps, 20000u);
  }
  table.expect_clean();
  ASSERT_TRUE(map.surveyed) << survey.summary().dump();
  ASSERT_EQ(map.fences.size(), 1u);
  EXPECT_TRUE(map.fences[0].certified);
  for (const auto& p : circle(c, 30, 32)) EXPECT_TRUE(map.fences[0].contains(p));
  EXPECT_GT(survey.summary()["contacts"].get<std::size_t>(), 0u);
}

TEST(Survey, KeepsSeparateBodiesInSeparateFences) {
  const Point2 a{110, 150}, b{190, 150};
  Table table{[&](Point2 p, double) { return distance(p, a) < 10 || distance(p, b) < 10; }};
  SearchMap map(2.8);
  Survey survey(options(), {circle(a, 10), circle(b, 10)}, 2, 20, {80, 80, 150}, map);
  std::size_t steps = 0;
  while (auto step = survey.next()) {
    survey.report(table.run(*step));
    ASSERT_LT(++steps, 20000u);
  }
  table.expect_clean();
  ASSERT_TRUE(map.surveyed);
  EXPECT_EQ(map.fences.size(), 2u);
}

TEST(Survey, FailsWhenTheFenceWouldLeaveTheEnvelope) {
  SearchMap map(2.8);
  WalkOptions o = options();
  Survey survey(o, {circle({5, 150}, 4)}, 2, 20, {80, 80, 150}, map);
  EXPECT_FALSE(survey.next());
  EXPECT_TRUE(map.survey_failed);
  EXPECT_FALSE(map.surveyed);
}

TEST(RadialSweep, OneHitPerRayOnAStarShapedPart) {
  auto ellipse = [](Point2 p, double) { return std::pow((p.x - 150) / 40, 2) + std::pow((p.y - 150) / 25, 2) < 1; };
  Table table{ellipse};
  RadialSweep sweep(10, options(), {80, 80, 150});
  walk(sweep, table);
  table.expect_clean();
  EXPECT_EQ(sweep.hits().size(), table.touches);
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
