#pragma once
// The drivers' error table (one per layer, like GRBL's report.h or
// libmodbus's modbus_strerror()).

#include <string>
#include <system_error>

#include "drivers/result.hpp"

namespace lamina::drivers {

enum class DeviceError {
  timeout = 1,           ///< the device did not answer within the operation's bound
  disconnected,          ///< the port or socket went away
  not_open,              ///< operation before open() or after close()
  protocol,              ///< garbage or an unexpected reply on the line
  alarm,                 ///< the machine is in alarm (limit, probe fail, abort...)
  rejected,              ///< the device refused the command (GRBL error:N, bad request)
  outside_envelope,      ///< a target lies outside the configured work envelope
  not_homed,             ///< the machine must be homed first
  busy,                  ///< another operation is in progress
  probe_in_contact,      ///< a probe move started in contact or inside material
  modbus_exception,      ///< a Modbus exception reply
  stopped,               ///< the operation was cut short by stop()
  unsupported,           ///< this device kind cannot do that (a table has no sample stream)
  io,                    ///< any other OS-level I/O failure
};

const std::error_category& device_category() noexcept;
std::error_code make_error_code(DeviceError e) noexcept;
const char* to_string(DeviceError e) noexcept;

/// Build an Error from a table entry and a sentence of detail.
Error make_error(DeviceError e, std::string detail);

}  // namespace lamina::drivers

template <>
struct std::is_error_code_enum<lamina::drivers::DeviceError> : std::true_type {};
