#pragma once
// Builds the configured machine ([machine] driver = sim | grbl | modbus | arm | ippdme)
// behind the one Device interface. main owns the result; nothing else knows
// which driver it is.

#include <memory>
#include <stdexcept>

#include <boost/asio/any_io_executor.hpp>

#include "daemon/config.hpp"
#include "drivers/device.hpp"
#include "protocol/status.hpp"

namespace spdlog {
class logger;
}

namespace lamina::daemon {

/// Thrown when the configured device cannot be built (a part file that does
/// not load, a fault spec that does not parse); the message says which.
struct DeviceSetupError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// What the status says of the configured machine: its kind, driver and
/// where it is reached, and the name `info` gives it.
protocol::DeviceSummary device_summary(const Config& config, const drivers::DeviceInfo& info);

/// The configured driver, wrapped in a drivers::EnvelopeGuard.
std::shared_ptr<drivers::Device> make_device(const Config& config, boost::asio::any_io_executor executor,
                                             std::shared_ptr<spdlog::logger> log);

}  // namespace lamina::daemon
