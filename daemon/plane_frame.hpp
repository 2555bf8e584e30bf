#pragma once
// The frame of a level plane n.p = c for a sweep normal n: two in-plane unit
// axes u, v with u x v = n. For n = +z the frame is the machine's own
// (u = x, v = y), so level coordinates are plain x, y and c is z.

#include <optional>

#include "drivers/device.hpp"
#include "reconstruct/geometry.hpp"

namespace lamina::daemon {

using drivers::Vec3;

double dot(const Vec3& a, const Vec3& b) noexcept;
Vec3 cross(const Vec3& a, const Vec3& b) noexcept;
double length(const Vec3& a) noexcept;

struct PlaneFrame {
  Vec3 u{1, 0, 0};  ///< first in-plane axis
  Vec3 v{0, 1, 0};  ///< second in-plane axis
  Vec3 n{0, 0, 1};  ///< sweep normal (unit)

  /// In-plane coordinates of a machine point.
  reconstruct::Point2 to_plane(const Vec3& p) const noexcept { return {dot(p, u), dot(p, v)}; }
  /// Level coordinate (n.p) of a machine point.
  double level_of(const Vec3& p) const noexcept { return dot(p, n); }
  /// The machine point with in-plane coordinates q on level c.
  Vec3 to_machine(const reconstruct::Point2& q, double c) const noexcept {
    return {q.x * u.x + q.y * v.x + c * n.x, q.x * u.y + q.y * v.y + c * n.y, q.x * u.z + q.y * v.z + c * n.z};
  }
};

/// The frame of a sweep normal; nullopt when the normal is zero or not finite.
/// The normal need not be unit length.
std::optional<PlaneFrame> make_plane_frame(const Vec3& normal) noexcept;

}  // namespace lamina::daemon
