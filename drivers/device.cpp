#include "drivers/device.hpp"

#include "drivers/errors.hpp"

namespace lamina::drivers {

const char* to_string(DeviceState s) noexcept {
  switch (s) {
    case DeviceState::disconnected: return "disconnected";
    case DeviceState::idle: return "idle";
    case DeviceState::homing: return "homing";
    case DeviceState::moving: return "moving";
    case DeviceState::probing: return "probing";
    case DeviceState::hold: return "hold";
    case DeviceState::alarm: return "alarm";
  }
  return "unknown";
}

void Device::scan_contour(const ContourScanRequest&, Handler<std::vector<ScanPoint>> done) {
  query_status([done = std::move(done), name = info().name](Result<DeviceStatus>) {
    done(make_error(DeviceError::unsupported, name + ": this device cannot scan a contour (no scanning probe)"));
  });
}

void Device::machine_time(Handler<double> done) {
  done(make_error(DeviceError::unsupported, "this machine keeps no clock of its own: its time is the wall clock's"));
}

}  // namespace lamina::drivers
