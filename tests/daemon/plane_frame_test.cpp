#include "daemon/plane_frame.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace lamina::daemon {
namespace {

void expect_orthonormal(const PlaneFrame& f) {
  EXPECT_NEAR(length(f.u), 1, 1e-12);
  EXPECT_NEAR(length(f.v), 1, 1e-12);
  EXPECT_NEAR(length(f.n), 1, 1e-12);
  EXPECT_NEAR(dot(f.u, f.v), 0, 1e-12);
  EXPECT_NEAR(dot(f.u, f.n), 0, 1e-12);
  EXPECT_NEAR(dot(f.v, f.n), 0, 1e-12);
  const Vec3 uxv = cross(f.u, f.v);  // right-handed: u x v = n
  EXPECT_NEAR(uxv.x, f.n.x, 1e-12);
  EXPECT_NEAR(uxv.y, f.n.y, 1e-12);
  EXPECT_NEAR(uxv.z, f.n.z, 1e-12);
}

TEST(PlaneFrame, VerticalNormalKeepsMachineXY) {
  const auto f = make_plane_frame({0, 0, 5});
  ASSERT_TRUE(f);
  EXPECT_EQ(f->u, (Vec3{1, 0, 0}));
  EXPECT_EQ(f->v, (Vec3{0, 1, 0}));
  const Vec3 p{12.5, -3, 40};
  EXPECT_EQ(f->to_plane(p), (reconstruct::Point2{12.5, -3}));
  EXPECT_EQ(f->level_of(p), 40);
}

TEST(PlaneFrame, GeneralNormalsGiveAnOrthonormalFrameThatRoundTrips) {
  for (const Vec3 n : {Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{1, 1, 1}, Vec3{-0.3, 0.2, -0.9}, Vec3{0, 0, -1}}) {
    const auto f = make_plane_frame(n);
    ASSERT_TRUE(f);
    expect_orthonormal(*f);
    const Vec3 p{3, -7, 11};
    const Vec3 back = f->to_machine(f->to_plane(p), f->level_of(p));
    EXPECT_NEAR(back.x, p.x, 1e-12);
    EXPECT_NEAR(back.y, p.y, 1e-12);
    EXPECT_NEAR(back.z, p.z, 1e-12);
  }
}

TEST(PlaneFrame, ZeroOrNonFiniteNormalHasNoFrame) {
  EXPECT_FALSE(make_plane_frame({0, 0, 0}));
  EXPECT_FALSE(make_plane_frame({NAN, 0, 1}));
  EXPECT_FALSE(make_plane_frame({INFINITY, 0, 1}));
}

}  // namespace
}  // namespace lamina::daemon
