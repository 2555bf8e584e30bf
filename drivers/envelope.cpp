#include "drivers/envelope.hpp"

#include <cmath>
#include <cstdio>

namespace lamina::drivers {

Result<void> Envelope::check(const Vec3& target) const {
  const struct {
    const char* axis;
    double value, lo, hi;
  } axes[] = {{"X", target.x, min.x, max.x}, {"Y", target.y, min.y, max.y}, {"Z", target.z, min.z, max.z}};
  for (const auto& a : axes) {
    if (!std::isfinite(a.value) || a.value < a.lo || a.value > a.hi) {
      char buffer[160];
      std::snprintf(buffer, sizeof buffer, "target %s=%.4f mm is outside the work envelope [%.4f, %.4f]", a.axis,
                    a.value, a.lo, a.hi);
      return make_error(DeviceError::outside_envelope, buffer);
    }
  }
  return {};
}

}  // namespace lamina::drivers
