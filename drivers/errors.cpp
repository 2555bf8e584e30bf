#include "drivers/errors.hpp"

namespace lamina::drivers {

const char* to_string(DeviceError e) noexcept {
  switch (e) {
    case DeviceError::timeout: return "timeout: the device did not answer in time; check the cable and power";
    case DeviceError::disconnected: return "disconnected: the port or socket went away; reconnect the device";
    case DeviceError::not_open: return "not open: open the device first";
    case DeviceError::protocol: return "protocol error: unexpected data on the line; check baud rate and device type";
    case DeviceError::alarm: return "alarm: the machine is in alarm; clear it once the cause is removed";
    case DeviceError::rejected: return "rejected: the device refused the command";
    case DeviceError::outside_envelope: return "outside envelope: target lies outside the configured work envelope";
    case DeviceError::not_homed: return "not homed: home the machine first";
    case DeviceError::busy: return "busy: another operation is in progress";
    case DeviceError::probe_in_contact: return "probe in contact: the probe move started touching or inside the part";
    case DeviceError::modbus_exception: return "modbus exception: the device answered with an exception";
    case DeviceError::stopped: return "stopped: the operation was stopped";
    case DeviceError::unsupported: return "unsupported: this device cannot do that";
    case DeviceError::io: return "I/O error";
  }
  return "unknown device error";
}

namespace {
class DeviceCategory final : public std::error_category {
public:
  const char* name() const noexcept override { return "lamina.device"; }
  std::string message(int code) const override { return to_string(static_cast<DeviceError>(code)); }
};
}  // namespace

const std::error_category& device_category() noexcept {
  static const DeviceCategory category;
  return category;
}

std::error_code make_error_code(DeviceError e) noexcept { return {static_cast<int>(e), device_category()}; }

Error make_error(DeviceError e, std::string detail) { return Error{make_error_code(e), std::move(detail)}; }

}  // namespace lamina::drivers
