#pragma once
// Blocking wrappers over the asynchronous Device operations, for a caller that
// runs on its own thread (the scan session), never on the device's executor.

#include <future>
#include <memory>
#include <utility>

#include "drivers/device.hpp"

namespace lamina::drivers {

/// Start `initiate(handler)` and block until the handler runs.
/// Usage: auto hit = wait<ProbeOutcome>([&](auto h) { device.probe(target, feed, h); });
template <class T, class Initiate>
Result<T> wait(Initiate&& initiate) {
  auto promise = std::make_shared<std::promise<Result<T>>>();
  auto future = promise->get_future();
  std::forward<Initiate>(initiate)(Handler<T>([promise](Result<T> r) { promise->set_value(std::move(r)); }));
  return future.get();
}

}  // namespace lamina::drivers
