#pragma once
// Fault injection, as given to `lamina-sim --fault SPEC` (and [sim] faults in
// the daemon's config): a comma list of items, all seeded by --seed so a run
// is reproducible.
//
//   drop=P                 drop each byte the machine sends with probability P
//                          (GRBL and arm lines, Modbus reply frames)
//   corrupt=P              flip one bit of each byte sent with probability P
//                          (Modbus TCP: MBAP header and function code only)
//   delay=MS               hold every reply back by MS milliseconds
//   disconnect-after=S     drop the link after S seconds of machine uptime
//   disconnect-commands=N  drop the link after N commands
//   reconnect-after=S      bring the link back S seconds after a disconnect (pty: same link path)
//   miss=P                 a real touch is not reported with probability P (the move runs on)
//   false-touch=P          a probe move triggers in free air with probability P
//   alarm-at=N             raise an alarm when command N arrives (GRBL: ALARM:1 hard limit)
//   modbus-exception=N     answer request N (and every Nth after it) with exception 4 (server failure)
//   silence-after=N        stop answering after N requests (the link stays up)
//
// Probabilities are in [0, 1]; counts are positive integers; times in seconds
// (or ms for delay, at most an hour) are positive.

#include <cstdint>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <string_view>

namespace lamina::sim {

struct FaultSpec {
  double drop_probability = 0;
  double corrupt_probability = 0;
  double delay_ms = 0;
  std::optional<double> disconnect_after_s;
  std::optional<std::uint64_t> disconnect_after_commands;
  std::optional<double> reconnect_after_s;
  double miss_probability = 0;
  double false_touch_probability = 0;
  std::optional<std::uint64_t> alarm_at_command;
  std::optional<std::uint64_t> modbus_exception_every;
  std::optional<std::uint64_t> silence_after_requests;

  bool any() const noexcept;
};

/// Thrown for a malformed SPEC; the message names the item.
struct FaultSpecError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

FaultSpec parse_fault_spec(std::string_view spec);

/// drop= and corrupt= as every emulator applies them to the bytes it sends:
/// each byte is dropped with probability drop, else one of its bits is
/// flipped with probability corrupt, drawn from a generator seeded once, so
/// the same seed and the same bytes give the same damage.
class ByteFaults {
public:
  ByteFaults(const FaultSpec& faults, std::uint64_t seed);

  /// Either probability is non-zero.
  bool active() const noexcept { return drop_ > 0 || corrupt_ > 0; }
  /// Damages `bytes` in place (dropped bytes are erased); only the first
  /// `corruptible` bytes may be corrupted (a frame's part that no transport
  /// checksum guards), any may be dropped. Returns how many were damaged.
  std::size_t apply(std::string& bytes, std::size_t corruptible = std::string::npos);

  std::uint64_t dropped() const noexcept { return dropped_; }
  std::uint64_t corrupted() const noexcept { return corrupted_; }

private:
  double drop_, corrupt_;
  std::mt19937_64 rng_;
  std::uint64_t dropped_ = 0, corrupted_ = 0;
};

/// The text of `lamina-sim --help` that documents SPEC.
extern const char* const k_fault_spec_help;

}  // namespace lamina::sim
