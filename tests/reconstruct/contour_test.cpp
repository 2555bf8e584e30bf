#include "reconstruct/contour.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace lamina::reconstruct {
namespace {

RawContour contour(std::vector<Point2> points, std::size_t line = 0) { return {std::move(points), line}; }

RawLevel level(double z, std::vector<RawContour> contours, std::size_t line = 0) { return {z, std::move(contours), line}; }

const std::vector<Point2> k_square{{0, 0}, {10, 0}, {10, 10}, {0, 10}};

TEST(Contour, CleaningRemovesDuplicatesCollinearPointsAndSpikes) {
  // A square with a repeated point, a point in the middle of an edge, and a
  // spike going out and back along the top edge.
  const std::vector<Point2> raw{{0, 0}, {0, 0}, {5, 0}, {10, 0}, {10, 10}, {5, 10}, {5, 14}, {5, 10}, {0, 10}, {0, 0}};
  Result<CleanLevel> r = clean_level(level(1, {contour(raw)}));
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& points = r.value().contours[0].points;
  EXPECT_EQ(points.size(), 4u);
  EXPECT_DOUBLE_EQ(std::abs(signed_area(points)), 100.0);
  EXPECT_GE(r.value().repairs.duplicates, 2u);
  EXPECT_GE(r.value().repairs.collinear, 1u);
  EXPECT_GE(r.value().repairs.spikes, 1u);
}

TEST(Contour, NonFiniteCoordinateNamesLevelLineAndContour) {
  auto bad = k_square;
  bad[2].y = std::numeric_limits<double>::quiet_NaN();
  Result<CleanLevel> r = clean_level(level(12.5, {contour(k_square, 3), contour(bad, 9)}, 2));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNonFinite);
  EXPECT_EQ(r.error().contour, 1u);
  EXPECT_EQ(r.error().contour_line, 9u);
  EXPECT_NE(r.error().message.find("z=12.5"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("line 2"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("contour 1 (line 9)"), std::string::npos) << r.error().message;
  bad[2].y = std::numeric_limits<double>::infinity();
  EXPECT_EQ(clean_level(level(0, {contour(bad)})).error().code, ErrorCode::kNonFinite);
  EXPECT_EQ(clean_level(level(std::nan(""), {contour(k_square)})).error().code, ErrorCode::kNonFinite);
}

TEST(Contour, APointCollinearHitsAndTwoPointsAreTooFew) {
  const std::vector<std::vector<Point2>> bad{
      {{3, 3}, {3, 3}, {3, 3}, {3, 3}},               // a point
      {{0, 0}, {1, 1}, {2, 2}, {3, 3}, {1.5, 1.5}},   // collinear hits
      {{0, 0}, {1, 0}},                               // two points
      {},                                             // nothing
  };
  for (const auto& points : bad) {
    Result<CleanLevel> r = clean_level(level(4, {contour(points, 7)}));
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kTooFewPoints);
    EXPECT_EQ(r.error().contour, 0u);
    EXPECT_NE(r.error().message.find("contour 0 (line 7)"), std::string::npos) << r.error().message;
  }
}

TEST(Contour, SelfIntersectionIsAnErrorWithItsPlace) {
  const std::vector<Point2> bowtie{{0, 0}, {10, 10}, {10, 0}, {0, 10}};
  Result<CleanLevel> r = clean_level(level(2, {contour(bowtie)}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kSelfIntersection);
  ASSERT_TRUE(r.error().where.has_value());
  EXPECT_NEAR(r.error().where->x, 5, 1e-9);
  EXPECT_NEAR(r.error().where->y, 5, 1e-9);
  // A contour that touches itself at a vertex (a figure of eight).
  const std::vector<Point2> eight{{0, 0}, {5, 5}, {10, 0}, {10, 10}, {5, 5}, {0, 10}};
  EXPECT_EQ(clean_level(level(2, {contour(eight)})).error().code, ErrorCode::kSelfIntersection);
}

TEST(Contour, CrossingAndTouchingContoursAreErrorsNamingBoth) {
  const std::vector<Point2> shifted{{5, 5}, {15, 5}, {15, 15}, {5, 15}};
  Result<CleanLevel> r = clean_level(level(3, {contour(k_square, 4), contour(shifted, 10)}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kContoursCross);
  EXPECT_EQ(r.error().contour, 0u);
  EXPECT_EQ(r.error().other_contour, 1u);
  EXPECT_NE(r.error().message.find("crosses contour 1 (line 10)"), std::string::npos) << r.error().message;
  // Touching at a corner.
  const std::vector<Point2> corner{{10, 10}, {20, 10}, {20, 20}, {10, 20}};
  Result<CleanLevel> t = clean_level(level(3, {contour(k_square), contour(corner)}));
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().code, ErrorCode::kContoursCross);
  EXPECT_NE(t.error().message.find("touches"), std::string::npos) << t.error().message;
}

TEST(Contour, ASliverAndNestedContoursAreValid) {
  const std::vector<Point2> sliver{{0, 0}, {100, 0}, {50, 0.01}};
  const std::vector<Point2> inner{{2, 2}, {8, 2}, {8, 8}, {2, 8}};
  EXPECT_TRUE(clean_level(level(0, {contour(sliver)})).ok());
  Result<CleanLevel> r = clean_level(level(0, {contour(k_square), contour(inner)}));
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.value().contours.size(), 2u);
  EXPECT_EQ(r.value().repairs.total(), 0u);
}

}  // namespace
}  // namespace lamina::reconstruct
