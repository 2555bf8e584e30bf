#include "daemon/trace_stream.hpp"

#include <utility>

namespace lamina::daemon {

namespace {
constexpr std::uint32_t k_take_point = 1u, k_end_of_level = 2u;
}

// Shared with the device's callbacks, which may run after the TraceStream is
// gone; `generation` tells a stopped stream's late callbacks from the current one's.
struct TraceStream::State {
  std::mutex mutex;
  std::condition_variable changed;
  std::deque<Trace> traces;
  Trace current;
  std::optional<drivers::Error> error;
  std::uint64_t generation = 0;
  bool running = false;
};

TraceStream::TraceStream(std::shared_ptr<drivers::Device> device)
    : device_(std::move(device)), state_(std::make_shared<State>()) {}

TraceStream::~TraceStream() { stop(); }

void TraceStream::start() {
  std::uint64_t generation = 0;
  {
    std::lock_guard lock(state_->mutex);
    if (state_->running) return;
    state_->running = true;
    state_->error.reset();
    // A trace the operator was making when the stream broke goes on: its
    // points from before the break are kept.
    generation = ++state_->generation;
  }
  std::weak_ptr<State> weak = state_;
  device_->start_stream(
      [weak, generation](const drivers::ArmSample& sample) {
        auto state = weak.lock();
        if (!state) return;
        std::lock_guard lock(state->mutex);
        if (state->generation != generation) return;
        if (sample.buttons & k_take_point) state->current.points.push_back(sample.position);
        if (sample.buttons & k_end_of_level) {
          state->traces.push_back(std::exchange(state->current, {}));
          state->changed.notify_all();
        }
      },
      [weak, generation](drivers::Result<void> ended) {
        auto state = weak.lock();
        if (!state) return;
        std::lock_guard lock(state->mutex);
        if (state->generation != generation) return;
        state->running = false;
        if (!ended) state->error = ended.error();
        else state->error = drivers::make_error(drivers::DeviceError::stopped, "the arm's stream ended");
        state->changed.notify_all();
      });
}

void TraceStream::stop() {
  {
    std::lock_guard lock(state_->mutex);
    if (!state_->running) return;
    state_->running = false;
    ++state_->generation;  // the ended handler of this stream is now stale
    state_->current = {};
  }
  device_->stop_stream();
}

TraceStream::Next TraceStream::next(std::chrono::milliseconds wait) {
  std::unique_lock lock(state_->mutex);
  state_->changed.wait_for(lock, wait, [&] { return !state_->traces.empty() || state_->error; });
  if (!state_->traces.empty()) {
    Trace t = std::move(state_->traces.front());
    state_->traces.pop_front();
    return t;
  }
  if (state_->error) return *std::exchange(state_->error, std::nullopt);
  return Timeout{};
}

void TraceStream::put_back(Trace trace) {
  std::lock_guard lock(state_->mutex);
  state_->traces.push_front(std::move(trace));
}

}  // namespace lamina::daemon
