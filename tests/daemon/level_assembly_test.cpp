#include "daemon/level_assembly.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "reconstruct/contour.hpp"
#include "reconstruct/geometry.hpp"

namespace lamina::daemon {
namespace {

using reconstruct::Point2;
const PlaneFrame k_flat{};

/// Ball centres on a circle at z, `count` of them, probed toward the centre (or away for a hole).
std::vector<LevelHit> circle(double cx, double cy, double radius, int count, double z, bool hole = false) {
  std::vector<LevelHit> hits;
  for (int i = 0; i < count; ++i) {
    const double a = 2 * std::numbers::pi * i / count;
    const Vec3 out{std::cos(a), std::sin(a), 0};
    hits.push_back({{cx + radius * out.x, cy + radius * out.y, z},
                    hole ? out : Vec3{-out.x, -out.y, 0}});
  }
  return hits;
}

AssemblyOptions spacing(double s, bool ordered = false) {
  AssemblyOptions o;
  o.point_spacing = s;
  o.ordered = ordered;
  return o;
}

/// A shape's ball-centre path as a contour-follow walk touches it: hits
/// every `step` mm along the closed polygon `path` (counter-clockwise round
/// material, clockwise round a hole, so the material is on the left),
/// beginning `start` mm along it, each probed toward the material (the left
/// normal), all turned by `degrees` about the origin and moved by `shift`,
/// with normal noise of `sigma` mm. The touch that would reach the first hit
/// again closes the trace and is not kept, as in ContourTrace.
std::vector<LevelHit> follow(const std::vector<Point2>& path, double step, double start, double degrees, Point2 shift,
                             double sigma = 0, unsigned seed = 1) {
  std::vector<double> at{0};
  for (std::size_t i = 0; i < path.size(); ++i) {
    const Point2& a = path[i];
    const Point2& b = path[(i + 1) % path.size()];
    at.push_back(at.back() + std::hypot(b.x - a.x, b.y - a.y));
  }
  const double length = at.back();
  const double turn = degrees * std::numbers::pi / 180, c = std::cos(turn), s = std::sin(turn);
  std::mt19937 random(seed);
  std::normal_distribution<double> noise(0, sigma > 0 ? sigma : 1);
  std::vector<LevelHit> hits;
  const auto count = static_cast<int>(std::floor(length / step));
  for (int k = 0; k < count; ++k) {
    const double u = std::fmod(start + k * step, length);
    const auto e = static_cast<std::size_t>(std::upper_bound(at.begin(), at.end(), u) - at.begin() - 1);
    const Point2& a = path[e % path.size()];
    const Point2& b = path[(e + 1) % path.size()];
    const double len = at[e + 1] - at[e], t = (u - at[e]) / len;
    Point2 q{a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)};
    const Point2 in{-(b.y - a.y) / len, (b.x - a.x) / len};
    if (sigma > 0) q.x += noise(random), q.y += noise(random);
    hits.push_back({{c * q.x - s * q.y + shift.x, s * q.x + c * q.y + shift.y, 0}, {c * in.x - s * in.y, s * in.x + c * in.y, 0}});
  }
  return hits;
}

std::vector<Point2> ring(double cx, double cy, double radius, bool hole = false, int sides = 180) {
  std::vector<Point2> p;
  for (int i = 0; i < sides; ++i) {
    const double a = (hole ? -1 : 1) * 2 * std::numbers::pi * i / sides;
    p.push_back({cx + radius * std::cos(a), cy + radius * std::sin(a)});
  }
  return p;
}

std::vector<Point2> rectangle(double x0, double y0, double x1, double y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }

void append(std::vector<LevelHit>& hits, const std::vector<LevelHit>& more) { hits.insert(hits.end(), more.begin(), more.end()); }

/// What the skin says of the level: "" when it takes it.
std::string refusal(const AssembledLevel& level) {
  const auto clean = reconstruct::clean_level(level.raw());
  return clean ? std::string() : clean.error().message;
}

std::vector<double> areas(const AssembledLevel& level) {
  std::vector<double> a;
  for (const auto& c : level.contours) a.push_back(std::fabs(reconstruct::signed_area(c.points)));
  std::sort(a.begin(), a.end());
  return a;
}

double longest_edge(const std::vector<Point2>& p) {
  double longest = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    longest = std::max(longest, std::hypot(p[(i + 1) % p.size()].x - p[i].x, p[(i + 1) % p.size()].y - p[i].y));
  return longest;
}

TEST(LevelAssembly, OrderedHitsOfACircleMakeOneContourInTheirOrder) {
  const auto hits = circle(150, 150, 30, 94, 10);  // ~2 mm apart
  const auto level = assemble_level(hits, 10, k_flat, spacing(2, true));
  ASSERT_EQ(level.contours.size(), 1u);
  ASSERT_EQ(level.contours[0].points.size(), hits.size());
  for (std::size_t i = 0; i < hits.size(); ++i) {
    EXPECT_DOUBLE_EQ(level.contours[0].points[i].x, hits[i].position.x);
    EXPECT_DOUBLE_EQ(level.contours[0].points[i].y, hits[i].position.y);
  }
  EXPECT_EQ(level.outliers, 0u);
  EXPECT_EQ(level.gaps, 0u);
  EXPECT_EQ(level.raw().z, 10);
}

TEST(LevelAssembly, ShuffledHitsAreChainedIntoTheSameClosedContour) {
  auto hits = circle(0, 0, 30, 94, 5);
  std::mt19937 random(3);
  std::shuffle(hits.begin(), hits.end(), random);
  const auto level = assemble_level(hits, 5, k_flat, spacing(2));
  ASSERT_EQ(level.contours.size(), 1u);
  const auto& p = level.contours[0].points;
  EXPECT_EQ(p.size(), hits.size());
  EXPECT_LT(longest_edge(p), 2.1);  // every step joins neighbours on the circle
  EXPECT_NEAR(std::fabs(reconstruct::signed_area(p)), std::numbers::pi * 900, 0.01 * std::numbers::pi * 900);
}

TEST(LevelAssembly, NoisyShuffledHitsStillMakeOneSimpleContour) {
  auto hits = circle(0, 0, 30, 188, 5);  // 1 mm apart
  std::mt19937 random(11);
  std::normal_distribution<double> noise(0, 0.05);
  for (auto& h : hits) h.position.x += noise(random), h.position.y += noise(random);
  std::shuffle(hits.begin(), hits.end(), random);
  const auto level = assemble_level(hits, 5, k_flat, spacing(1));
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_GE(level.contours[0].points.size(), hits.size() - 2);
  EXPECT_NEAR(reconstruct::perimeter(level.contours[0].points), 2 * std::numbers::pi * 30, 3.0);
}

TEST(LevelAssembly, SeparateBodiesAndHolesSplitIntoSeveralContours) {
  auto hits = circle(0, 0, 30, 94, 0);
  const auto hole = circle(0, 0, 15, 47, 0, true);
  const auto other = circle(100, 0, 10, 31, 0);
  hits.insert(hits.end(), hole.begin(), hole.end());
  hits.insert(hits.end(), other.begin(), other.end());
  std::mt19937 random(5);
  std::shuffle(hits.begin(), hits.end(), random);
  const auto level = assemble_level(hits, 0, k_flat, spacing(2));
  ASSERT_EQ(level.contours.size(), 3u);
  std::vector<std::size_t> sizes;
  for (const auto& c : level.contours) sizes.push_back(c.points.size());
  std::sort(sizes.begin(), sizes.end());
  EXPECT_EQ(sizes, (std::vector<std::size_t>{31, 47, 94}));
}

TEST(LevelAssembly, ContourFollowOfTwoContoursInSequenceSplitsAtTheJump) {
  auto hits = circle(0, 0, 20, 63, 0);
  const auto second = circle(60, 0, 20, 63, 0);
  hits.insert(hits.end(), second.begin(), second.end());
  const auto level = assemble_level(hits, 0, k_flat, spacing(2, true));
  ASSERT_EQ(level.contours.size(), 2u);
  EXPECT_EQ(level.contours[0].points.size(), 63u);
  EXPECT_EQ(level.contours[1].points.size(), 63u);
}

// A contour followed a second time from another start (the walk met a wall
// it had followed and followed it again): one contour, the hits of both
// traces on it, simple, the area of the section.
TEST(LevelAssembly, AContourFollowedTwiceFromAnotherStartIsOneSimpleContour) {
  const std::vector<std::vector<Point2>> shapes{ring(0, 0, 15), rectangle(-20, -8, 20, 8),
                                                {{0, 0}, {30, 0}, {30, 24}, {18, 24}, {18, 6}, {12, 6}, {12, 24}, {0, 24}}};
  for (std::size_t k = 0; k < shapes.size(); ++k)
    for (double degrees : {0.0, 37.0, 113.0, 251.0}) {
      SCOPED_TRACE("shape " + std::to_string(k) + ", turned " + std::to_string(degrees));
      const Point2 shift{140, 120};
      auto hits = follow(shapes[k], 2, 0.3, degrees, shift, 0.002, 1);
      const std::size_t first = hits.size();
      append(hits, follow(shapes[k], 2, 0.4 * reconstruct::perimeter(shapes[k]) + 1.1, degrees, shift, 0.002, 2));
      const auto level = assemble_level(hits, 0, k_flat, spacing(2, true));
      ASSERT_EQ(level.contours.size(), 1u);
      EXPECT_EQ(refusal(level), "");
      EXPECT_EQ(level.retraced, 1u);
      EXPECT_GE(level.contours[0].points.size(), first);
      const double area = std::fabs(reconstruct::signed_area(shapes[k]));
      EXPECT_NEAR(areas(level)[0], area, 0.02 * area);
    }
}

// Neighbouring pieces followed one after the other, the second begun next to
// where the first closed, nearer than the gap threshold: two contours, each
// its own, not one chain whose bridging edges cross.
TEST(LevelAssembly, NeighboursFollowedOneAfterTheOtherStayApart) {
  for (double apart : {1.0, 3.0, 5.0})
    for (double degrees : {0.0, 37.0, 200.0}) {
      SCOPED_TRACE("ball paths " + std::to_string(apart) + " mm apart, turned " + std::to_string(degrees));
      const Point2 shift{60, 200};
      // Two branches side by side: each trace begins at its point nearest the other.
      auto hits = follow(ring(0, 0, 10), 2, 0, degrees, shift);
      append(hits, follow(ring(20 + apart, 0, 10), 2, std::numbers::pi * 10, degrees, shift));
      auto level = assemble_level(hits, 0, k_flat, spacing(2, true));
      ASSERT_EQ(level.contours.size(), 2u);
      EXPECT_EQ(refusal(level), "");
      EXPECT_EQ(level.retraced, 0u);
      EXPECT_NEAR(areas(level)[0], std::numbers::pi * 100, 0.02 * std::numbers::pi * 100);
      EXPECT_NEAR(areas(level)[1], std::numbers::pi * 100, 0.02 * std::numbers::pi * 100);
      // A hole followed from inside right after the wall round it.
      hits = follow(ring(0, 0, 10 + apart + 4), 2, 0, degrees, shift);
      append(hits, follow(ring(0, 0, 4, true), 2, 0, degrees, shift));
      level = assemble_level(hits, 0, k_flat, spacing(2, true));
      ASSERT_EQ(level.contours.size(), 2u);
      EXPECT_EQ(refusal(level), "");
    }
}

// Two bodies across a slot whose ball-centre paths run 0.8 mm apart, the
// first followed twice: the second trace goes into the first's contour, and
// the slot's far wall (material on the other side) stays with its own body.
TEST(LevelAssembly, TheFarWallOfANarrowSlotIsNotTakenForARetrace) {
  for (double degrees : {0.0, 37.0, 90.0, 301.0}) {
    SCOPED_TRACE("turned " + std::to_string(degrees));
    const Point2 shift{150, 150};
    const auto left = rectangle(-30, -10, 0, 10), right = rectangle(0.8, -10, 30.8, 10);
    auto hits = follow(left, 2, 0.5, degrees, shift, 0.002, 3);
    append(hits, follow(right, 2, 0.5, degrees, shift, 0.002, 4));
    append(hits, follow(left, 2, 37.3, degrees, shift, 0.002, 5));
    const auto level = assemble_level(hits, 0, k_flat, spacing(2, true));
    ASSERT_EQ(level.contours.size(), 2u);
    EXPECT_EQ(refusal(level), "");
    EXPECT_EQ(level.retraced, 1u);
    EXPECT_NEAR(areas(level)[0], 600, 12);
    EXPECT_NEAR(areas(level)[1], 600, 12);
  }
}

TEST(LevelAssembly, IsolatedHitsAndSpikesAreRejected) {
  auto hits = circle(0, 0, 30, 94, 0);
  hits.push_back({{80, 80, 0}, {}});                          // a false touch far away
  hits.insert(hits.begin() + 40, LevelHit{{hits[40].position.x * 0.85, hits[40].position.y * 0.85, 0}, {}});  // 4.5 mm spike
  const auto level = assemble_level(hits, 0, k_flat, spacing(2, true));
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_EQ(level.contours[0].points.size(), 94u);
  EXPECT_EQ(level.outliers, 2u);
}

TEST(LevelAssembly, ASpikeDistanceBelowTheContoursOwnBendKeepsTheContour) {
  // A tight spike distance: far below the sagitta of a 9 mm circle probed
  // every 3 mm (0.5 mm) and the corners of a 40 mm square probed every
  // 3 mm, off the grid. The bend is the part's, not a spike: every hit stays.
  AssemblyOptions tight = spacing(3, true);
  tight.outlier_distance = 0.05;
  const auto round = assemble_level(circle(0, 0, 9, 19, 0), 0, k_flat, tight);
  ASSERT_EQ(round.contours.size(), 1u);
  EXPECT_EQ(round.contours[0].points.size(), 19u);
  EXPECT_EQ(round.outliers, 0u);
  std::vector<LevelHit> square;
  const auto side = [&](double x0, double y0, double dx, double dy) {
    for (double t = 1.3; t < 40; t += 3) square.push_back({{x0 + t * dx, y0 + t * dy, 0}, {-dy, dx, 0}});
  };
  side(-20, -20, 1, 0), side(20, -20, 0, 1), side(20, 20, -1, 0), side(-20, 20, 0, -1);
  const auto box = assemble_level(square, 0, k_flat, tight);
  ASSERT_EQ(box.contours.size(), 1u);
  EXPECT_EQ(box.contours[0].points.size(), square.size());
  // A real spike still goes, at that distance.
  auto spiked = circle(0, 0, 30, 63, 0);
  spiked[20].position = {spiked[20].position.x * 0.9, spiked[20].position.y * 0.9, 0};  // 3 mm in
  const auto level = assemble_level(spiked, 0, k_flat, tight);
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_EQ(level.contours[0].points.size(), 62u);
  EXPECT_EQ(level.outliers, 1u);
}

TEST(LevelAssembly, AGapFromMissedTouchesIsClosedAndReported) {
  auto hits = circle(0, 0, 30, 94, 0);
  hits.erase(hits.begin() + 10, hits.begin() + 14);  // ~10 mm without hits
  std::mt19937 random(8);
  std::shuffle(hits.begin(), hits.end(), random);
  const auto level = assemble_level(hits, 0, k_flat, spacing(2));
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_EQ(level.contours[0].points.size(), 90u);
  EXPECT_EQ(level.gaps, 1u);
  EXPECT_NEAR(level.contours[0].largest_gap, 2 * 30 * std::sin(5 * std::numbers::pi / 94), 1e-9);  // the chord over 4 missing hits
  EXPECT_FALSE(level.warnings.empty());
}

TEST(LevelAssembly, DuplicatesAreMerged) {
  auto hits = circle(0, 0, 30, 94, 0);
  hits.push_back(hits[7]);
  hits.push_back(hits[7]);
  const auto level = assemble_level(hits, 0, k_flat, spacing(2));
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_EQ(level.contours[0].points.size(), 94u);
  EXPECT_EQ(level.duplicates, 2u);
}

TEST(LevelAssembly, DegenerateInputsGiveNoContourAndNoCrash) {
  EXPECT_TRUE(assemble_level({}, 0, k_flat, spacing(2)).contours.empty());
  const auto one = assemble_level({{{1, 2, 0}, {}}}, 0, k_flat, spacing(2));  // a point
  EXPECT_TRUE(one.contours.empty());
  EXPECT_EQ(one.outliers, 1u);
  std::vector<LevelHit> line;
  for (int i = 0; i < 10; ++i) line.push_back({{double(i), 0, 0}, {}});   // collinear
  const auto flat = assemble_level(line, 0, k_flat, spacing(1));
  EXPECT_TRUE(flat.contours.empty());
  EXPECT_EQ(flat.outliers, 10u);
  const auto same = assemble_level({{{1, 1, 0}, {}}, {{1, 1, 0}, {}}, {{1, 1, 0}, {}}}, 0, k_flat, spacing(1));
  EXPECT_TRUE(same.contours.empty());
  const auto nan = assemble_level({{{NAN, 1, 0}, {}}}, 0, k_flat, spacing(1));
  EXPECT_EQ(nan.outliers, 1u);
}

TEST(LevelAssembly, ASliverIsKept) {
  std::vector<LevelHit> hits;  // 40 x 0.5 mm, hits 1 mm apart
  for (int i = 0; i <= 40; ++i) hits.push_back({{double(i), 0, 0}, {}});
  for (int i = 40; i >= 0; --i) hits.push_back({{double(i), 0.5, 0}, {}});
  const auto level = assemble_level(hits, 0, k_flat, spacing(1, true));
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_NEAR(std::fabs(reconstruct::signed_area(level.contours[0].points)), 20, 1e-9);
}

TEST(LevelAssembly, TiltedLevelPlaneUsesThePlaneFrame) {
  const auto frame = make_plane_frame({1, 0, 1});
  ASSERT_TRUE(frame);
  std::vector<LevelHit> hits;
  for (const auto& h : circle(0, 0, 20, 63, 0)) {
    // circle in plane coordinates on level c = 7
    const Vec3 p = frame->to_machine({h.position.x, h.position.y}, 7);
    hits.push_back({p, {}});
  }
  const auto level = assemble_level(hits, 7, *frame, spacing(2, true));
  ASSERT_EQ(level.contours.size(), 1u);
  EXPECT_NEAR(level.contours[0].points[0].x, 20, 1e-9);
  EXPECT_NEAR(level.contours[0].points[0].y, 0, 1e-9);
  EXPECT_EQ(level.raw().z, 7);
}

}  // namespace
}  // namespace lamina::daemon
