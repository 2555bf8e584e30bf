#pragma once
// TraceStream: an arm's sample stream (DESIGN.md 4.6) cut into traces, for
// the `trace` strategy. The operator presses "take point" (bit 0) for each
// point and "end of level" (bit 1) when a level is traced; each end of level
// closes one Trace, the take-point samples since the previous one, in order.
//
//   Device::start_stream ─► on_sample (io thread) ─► queue of Traces ─► next() (scan thread)
//
// The scan thread asks next() with a timeout, so it can look at its pause
// and abort flags while the operator works. A trace that belongs to a later
// level (the operator moved on) goes back with put_back(). When the stream
// ends with an error (a dropout, a garbage stream, the port gone), next()
// returns it once; start() begins a new stream after the operator has
// cleared the fault.

#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <variant>
#include <vector>

#include "drivers/device.hpp"

namespace lamina::daemon {

struct Trace {
  std::vector<drivers::Vec3> points;  ///< stylus ball centres of the take-point presses, in order
};

class TraceStream {
public:
  explicit TraceStream(std::shared_ptr<drivers::Device> device);
  ~TraceStream();  ///< stops the stream
  TraceStream(const TraceStream&) = delete;
  TraceStream& operator=(const TraceStream&) = delete;

  /// Starts (or restarts, after an error) the device's stream; a restart
  /// continues the trace in progress.
  void start();
  /// Stops the stream; a trace in progress is dropped.
  void stop();

  struct Timeout {};
  using Next = std::variant<Trace, drivers::Error, Timeout>;
  /// The oldest complete trace, the error that ended the stream, or Timeout
  /// after `wait` with neither.
  Next next(std::chrono::milliseconds wait);
  /// Gives a trace back; the next call of next() returns it first.
  void put_back(Trace trace);

private:
  struct State;
  std::shared_ptr<drivers::Device> device_;
  std::shared_ptr<State> state_;
};

}  // namespace lamina::daemon
