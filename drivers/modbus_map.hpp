#pragma once
// The Modbus register map of a table (DESIGN.md section 4.5) as a plain,
// configurable struct: every address, the word order of 32-bit values, the
// coordinate scale, the status bits and the command codes. The default is the
// documented map; the driver (drivers/modbus_device) and the emulator
// (sim/modbus_emulator) share this one description.
//
//   holding (read/write)                 input (read only)
//   0-1 target X  (int32, um)            0     status bits
//   2-3 target Y                         1     alarm code
//   4-5 target Z                         2     move sequence (+1 when a move ends)
//   6   feed (mm/min)                    3-8   actual X/Y/Z (int32, um)
//   7   mode (0 move, 1 probe)           9-14  X/Y/Z latched at touch
//   8   command (1 go, 2 stop, 3 home, 4 clear alarm; zeroed when taken)

#include <cstdint>
#include <string>

#include "drivers/result.hpp"

namespace lamina::drivers {

enum class WordOrder {
  high_first,  ///< register n holds bits 31..16 (the documented default)
  low_first,   ///< register n holds bits 15..0
};

struct ModbusRegisterMap {
  // Holding registers.
  int target_x = 0;   ///< first of two registers
  int target_y = 2;
  int target_z = 4;
  int feed = 6;       ///< one register, mm/min times feed_scale
  int mode = 7;
  int command = 8;

  // Input registers.
  int status = 0;
  int alarm_code = 1;
  int sequence = 2;
  int actual_x = 3;   ///< first of two registers
  int actual_y = 5;
  int actual_z = 7;
  int touch_x = 9;
  int touch_y = 11;
  int touch_z = 13;

  WordOrder word_order = WordOrder::high_first;
  double units_per_mm = 1000.0;   ///< coordinate counts per mm (1000: um)
  double feed_scale = 1.0;        ///< feed register counts per mm/min

  // Values of the mode register.
  std::uint16_t mode_move = 0;
  std::uint16_t mode_probe = 1;

  // Values of the command register.
  std::uint16_t command_go = 1;
  std::uint16_t command_stop = 2;
  std::uint16_t command_home = 3;
  std::uint16_t command_clear_alarm = 4;

  // Bit numbers in the status register.
  int bit_ready = 0;
  int bit_moving = 1;
  int bit_in_position = 2;
  int bit_touched = 3;
  int bit_alarm = 4;
  int bit_homed = 5;
  int bit_missed = 6;

  /// Lowest and one-past-highest holding / input address the map uses (so
  /// each block can be read or written in one request).
  int holding_begin() const noexcept;
  int holding_end() const noexcept;
  int input_begin() const noexcept;
  int input_end() const noexcept;

  /// Ok, or an error naming the first overlapping or out-of-range address.
  Result<void> validate() const;
};

/// Alarm codes the emulator raises in the alarm-code register (a real table
/// documents its own; the driver maps these to typed errors and shows the
/// number otherwise).
enum class ModbusAlarm : std::uint16_t {
  none = 0,
  outside_envelope = 1,  ///< a target beyond the soft limits
  probe_in_contact = 2,  ///< a probe move started touching, or a move would collide
  not_homed = 3,         ///< go before home
  bad_request = 4,       ///< unknown mode, zero feed
};
const char* to_string(ModbusAlarm alarm) noexcept;

/// Pack a coordinate (mm) into two registers at dest[0..1]. An error when it
/// does not fit a signed 32-bit count.
Result<void> encode_coordinate(const ModbusRegisterMap& map, double mm, std::uint16_t* dest);
/// Unpack two registers into mm.
double decode_coordinate(const ModbusRegisterMap& map, const std::uint16_t* src) noexcept;

/// Feed in mm/min to its register value (an error when it does not fit 1..65535).
Result<std::uint16_t> encode_feed(const ModbusRegisterMap& map, double feed_mm_per_min);
double decode_feed(const ModbusRegisterMap& map, std::uint16_t value) noexcept;

/// Human sentence for a Modbus exception code (1 illegal function ... 11).
std::string modbus_exception_name(int code);

}  // namespace lamina::drivers
