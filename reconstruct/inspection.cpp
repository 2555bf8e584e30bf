#include "reconstruct/inspection.hpp"

#include <algorithm>
#include <cmath>

namespace lamina::reconstruct {

RigidTransform RigidTransform::translation(const Point3& t) noexcept {
  RigidTransform r;
  r.m[3] = t.x, r.m[7] = t.y, r.m[11] = t.z;
  return r;
}

RigidTransform RigidTransform::rotation(const Point3& axis, double angle_rad, const Point3& centre) noexcept {
  // Rodrigues: R = cos I + sin [k]x + (1 - cos) k k^T, then p -> R (p - c) + c.
  const double len = std::sqrt(axis.x * axis.x + axis.y * axis.y + axis.z * axis.z);
  RigidTransform r;
  if (!(len > 0)) return r;
  const double x = axis.x / len, y = axis.y / len, z = axis.z / len;
  const double c = std::cos(angle_rad), s = std::sin(angle_rad), k = 1 - c;
  const double rot[9] = {c + x * x * k,     x * y * k - z * s, x * z * k + y * s,
                         y * x * k + z * s, c + y * y * k,     y * z * k - x * s,
                         z * x * k - y * s, z * y * k + x * s, c + z * z * k};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[4 * i + j] = rot[3 * i + j];
  const double cv[3] = {centre.x, centre.y, centre.z};
  for (int i = 0; i < 3; ++i) r.m[4 * i + 3] = cv[i] - (rot[3 * i] * cv[0] + rot[3 * i + 1] * cv[1] + rot[3 * i + 2] * cv[2]);
  return r;
}

Point3 RigidTransform::apply(const Point3& p) const noexcept {
  return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
          m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
}

Point3 RigidTransform::rotate(const Point3& v) const noexcept {
  return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
          m[8] * v.x + m[9] * v.y + m[10] * v.z};
}

RigidTransform RigidTransform::inverse() const noexcept {
  // [R t]^-1 = [R^T  -R^T t]
  RigidTransform r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[4 * i + j] = m[4 * j + i];
  for (int i = 0; i < 3; ++i) r.m[4 * i + 3] = -(r.m[4 * i] * m[3] + r.m[4 * i + 1] * m[7] + r.m[4 * i + 2] * m[11]);
  return r;
}

RigidTransform operator*(const RigidTransform& a, const RigidTransform& b) noexcept {
  RigidTransform r;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      double sum = 0;
      for (int k = 0; k < 4; ++k) sum += a.m[4 * i + k] * b.m[4 * k + j];
      r.m[4 * i + j] = sum;
    }
  return r;
}

double RigidTransform::rotation_angle() const noexcept {
  // trace R = 1 + 2 cos angle; for small angles the antisymmetric part is better conditioned.
  const double ax = m[9] - m[6], ay = m[2] - m[8], az = m[4] - m[1];
  const double s = 0.5 * std::sqrt(ax * ax + ay * ay + az * az);
  const double c = 0.5 * (m[0] + m[5] + m[10] - 1);
  return std::atan2(s, c);
}

double RigidTransform::displacement_bound(const Point3& lo, const Point3& hi) const noexcept {
  // A point moves by (R - I) p + t; over a box the largest |...| is at a corner
  // (a convex function of p).
  double worst = 0;
  for (int corner = 0; corner < 8; ++corner) {
    const Point3 p{corner & 1 ? hi.x : lo.x, corner & 2 ? hi.y : lo.y, corner & 4 ? hi.z : lo.z};
    const Point3 q = apply(p);
    worst = std::max(worst, std::sqrt((q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y) + (q.z - p.z) * (q.z - p.z)));
  }
  return worst;
}

void check_tolerance(const Tolerance& tolerance) {
  if (!std::isfinite(tolerance.lower) || !std::isfinite(tolerance.upper))
    throw InspectionError("tolerance: the bounds must be finite numbers (mm)");
  if (!(tolerance.lower < tolerance.upper))
    throw InspectionError("tolerance: the lower bound " + std::to_string(tolerance.lower) +
                          " mm must be below the upper bound " + std::to_string(tolerance.upper) + " mm");
}

std::string_view to_string(Alignment alignment) noexcept {
  return alignment == Alignment::best_fit ? "best-fit" : "none";
}

std::optional<Alignment> alignment_from_name(std::string_view name) noexcept {
  if (name == "none") return Alignment::none;
  if (name == "best-fit") return Alignment::best_fit;
  return std::nullopt;
}

DeviationStats deviation_stats(const std::vector<double>& deviations, const Tolerance& tolerance) {
  DeviationStats s;
  if (deviations.empty()) return s;
  s.count = deviations.size();
  s.min = s.max = deviations.front();
  double sum = 0, sum_squares = 0;
  std::size_t within = 0;
  for (double d : deviations) {
    s.min = std::min(s.min, d);
    s.max = std::max(s.max, d);
    sum += d;
    sum_squares += d * d;
    within += d >= tolerance.lower && d <= tolerance.upper;
  }
  const double n = static_cast<double>(s.count);
  s.mean = sum / n;
  s.rms = std::sqrt(sum_squares / n);
  // About the mean in a second pass: sum_squares / n - mean^2 cancels badly
  // when the spread is a micrometre on a mean of a millimetre.
  double spread = 0;
  for (double d : deviations) spread += (d - s.mean) * (d - s.mean);
  s.sigma = std::sqrt(spread / n);
  s.within_tolerance = static_cast<double>(within) / n;
  return s;
}

void Box3::add(const Point3& p) noexcept {
  if (empty) {
    min = max = p;
    empty = false;
    return;
  }
  min = {std::min(min.x, p.x), std::min(min.y, p.y), std::min(min.z, p.z)};
  max = {std::max(max.x, p.x), std::max(max.y, p.y), std::max(max.z, p.z)};
}

bool Box3::overlaps(const Box3& other, double margin) const noexcept {
  if (empty || other.empty) return false;
  return min.x - margin <= other.max.x && other.min.x - margin <= max.x && min.y - margin <= other.max.y &&
         other.min.y - margin <= max.y && min.z - margin <= other.max.z && other.min.z - margin <= max.z;
}

double Box3::diagonal() const noexcept {
  if (empty) return 0;
  return std::sqrt((max.x - min.x) * (max.x - min.x) + (max.y - min.y) * (max.y - min.y) +
                   (max.z - min.z) * (max.z - min.z));
}

}  // namespace lamina::reconstruct
