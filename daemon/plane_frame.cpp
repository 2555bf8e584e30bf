#include "daemon/plane_frame.hpp"

#include <cmath>

namespace lamina::daemon {

double dot(const Vec3& a, const Vec3& b) noexcept { return a.x * b.x + a.y * b.y + a.z * b.z; }

Vec3 cross(const Vec3& a, const Vec3& b) noexcept {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

double length(const Vec3& a) noexcept { return std::sqrt(dot(a, a)); }

std::optional<PlaneFrame> make_plane_frame(const Vec3& normal) noexcept {
  const double len = length(normal);
  if (!std::isfinite(len) || len < 1e-12) return std::nullopt;
  PlaneFrame frame;
  frame.n = {normal.x / len, normal.y / len, normal.z / len};
  // Project the machine x axis into the plane (y when n is close to x), so a
  // vertical normal keeps u = x exactly.
  const Vec3 helper = std::fabs(frame.n.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  const double along = dot(helper, frame.n);
  Vec3 u{helper.x - along * frame.n.x, helper.y - along * frame.n.y, helper.z - along * frame.n.z};
  const double ulen = length(u);
  frame.u = {u.x / ulen, u.y / ulen, u.z / ulen};
  frame.v = cross(frame.n, frame.u);
  return frame;
}

}  // namespace lamina::daemon
