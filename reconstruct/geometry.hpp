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

/// Signed area of a closed polygon (implicitly closed): positive when
/// counter-clockwise.
double signed_area(const std::vector<Point2>& polygon) noexcept;

/// Length of a closed polygon, including the closing edge.
double perimeter(const std::vector<Point2>& polygon) noexcept;

}  // namespace lamina::reconstruct
