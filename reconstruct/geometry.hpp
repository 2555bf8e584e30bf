#pragma once
// Plain value types for the geometry of levels and skins. No CGAL here:
// CGAL stays inside the .cpp files that need it (DESIGN.md section 3).

#include <vector>

namespace lamina::reconstruct {

/// A point in a level's plane, mm.
struct Point2 {
  double x = 0, y = 0;
  friend bool operator==(const Point2&, const Point2&) = default;
};

/// A point in space, mm.
struct Point3 {
  double x = 0, y = 0, z = 0;
  friend bool operator==(const Point3&, const Point3&) = default;
};

/// The nearest float32 number: the coordinates a PLY or STL file stores.
/// The skin builds on such coordinates (see Skin), so that what it checks
/// is what the files hold. Values beyond float32's range stay as they are.
inline double to_float_grid(double v) noexcept {
  const float f = static_cast<float>(v);
  return f - f == 0 ? static_cast<double>(f) : v;  // f is finite
}
inline bool on_float_grid(double v) noexcept { return to_float_grid(v) == v; }

/// Signed area of a closed polygon (implicitly closed): positive when
/// counter-clockwise.
double signed_area(const std::vector<Point2>& polygon) noexcept;

/// Length of a closed polygon, including the closing edge.
double perimeter(const std::vector<Point2>& polygon) noexcept;

}  // namespace lamina::reconstruct
