#pragma once
// The configured work envelope: nothing is ever commanded outside it
// (DESIGN.md section 5).

#include <string>

#include "drivers/device.hpp"

namespace lamina::drivers {

struct Envelope {
  Vec3 min;   ///< mm
  Vec3 max;   ///< mm

  bool contains(const Vec3& p) const noexcept {
    return p.x >= min.x && p.x <= max.x && p.y >= min.y && p.y <= max.y && p.z >= min.z && p.z <= max.z;
  }
  /// Ok, or an outside_envelope error naming the axis and the limit.
  Result<void> check(const Vec3& target) const;
};

}  // namespace lamina::drivers
