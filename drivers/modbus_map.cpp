#include "drivers/modbus_map.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "drivers/errors.hpp"

namespace lamina::drivers {

namespace {

struct Field {
  const char* name;
  int address;
  int width;  // registers
};

std::array<Field, 6> holding_fields(const ModbusRegisterMap& m) {
  return {{{"target_x", m.target_x, 2},
           {"target_y", m.target_y, 2},
           {"target_z", m.target_z, 2},
           {"feed", m.feed, 1},
           {"mode", m.mode, 1},
           {"command", m.command, 1}}};
}

std::array<Field, 9> input_fields(const ModbusRegisterMap& m) {
  return {{{"status", m.status, 1},
           {"alarm_code", m.alarm_code, 1},
           {"sequence", m.sequence, 1},
           {"actual_x", m.actual_x, 2},
           {"actual_y", m.actual_y, 2},
           {"actual_z", m.actual_z, 2},
           {"touch_x", m.touch_x, 2},
           {"touch_y", m.touch_y, 2},
           {"touch_z", m.touch_z, 2}}};
}

template <class Fields>
std::pair<int, int> span(const Fields& fields) {
  int begin = std::numeric_limits<int>::max();
  int end = 0;
  for (const auto& f : fields) {
    begin = std::min(begin, f.address);
    end = std::max(end, f.address + f.width);
  }
  return {begin, end};
}

template <class Fields>
Result<void> check_block(const Fields& fields, const char* block) {
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const auto& a = fields[i];
    if (a.address < 0 || a.address + a.width > 65536) {
      return make_error(DeviceError::rejected, std::string("modbus map: ") + block + " register " + a.name +
                                                   " has address " + std::to_string(a.address) +
                                                   ", outside 0..65535");
    }
    for (std::size_t j = i + 1; j < fields.size(); ++j) {
      const auto& b = fields[j];
      if (a.address < b.address + b.width && b.address < a.address + a.width) {
        return make_error(DeviceError::rejected, std::string("modbus map: ") + block + " registers " + a.name +
                                                     " and " + b.name + " overlap at address " +
                                                     std::to_string(std::max(a.address, b.address)));
      }
    }
  }
  const auto [begin, end] = span(fields);
  if (end - begin > 123) {
    return make_error(DeviceError::rejected, std::string("modbus map: the ") + block +
                                                 " registers span more than 123 addresses; keep them together");
  }
  return {};
}

}  // namespace

int ModbusRegisterMap::holding_begin() const noexcept { return span(holding_fields(*this)).first; }
int ModbusRegisterMap::holding_end() const noexcept { return span(holding_fields(*this)).second; }
int ModbusRegisterMap::input_begin() const noexcept { return span(input_fields(*this)).first; }
int ModbusRegisterMap::input_end() const noexcept { return span(input_fields(*this)).second; }

Result<void> ModbusRegisterMap::validate() const {
  if (auto r = check_block(holding_fields(*this), "holding"); !r) return r;
  if (auto r = check_block(input_fields(*this), "input"); !r) return r;
  if (!(units_per_mm > 0) || !std::isfinite(units_per_mm)) {
    return make_error(DeviceError::rejected, "modbus map: units_per_mm must be a positive number");
  }
  if (!(feed_scale > 0) || !std::isfinite(feed_scale)) {
    return make_error(DeviceError::rejected, "modbus map: feed_scale must be a positive number");
  }
  const std::array<int, 7> bits{bit_ready, bit_moving, bit_in_position, bit_touched, bit_alarm, bit_homed, bit_missed};
  for (std::size_t i = 0; i < bits.size(); ++i) {
    if (bits[i] < 0 || bits[i] > 15) return make_error(DeviceError::rejected, "modbus map: a status bit is outside 0..15");
    for (std::size_t j = i + 1; j < bits.size(); ++j) {
      if (bits[i] == bits[j]) return make_error(DeviceError::rejected, "modbus map: two status bits share bit " + std::to_string(bits[i]));
    }
  }
  const std::array<std::uint16_t, 4> commands{command_go, command_stop, command_home, command_clear_alarm};
  for (std::size_t i = 0; i < commands.size(); ++i) {
    if (commands[i] == 0) return make_error(DeviceError::rejected, "modbus map: command value 0 means 'no command'");
    for (std::size_t j = i + 1; j < commands.size(); ++j) {
      if (commands[i] == commands[j]) return make_error(DeviceError::rejected, "modbus map: two commands share value " + std::to_string(commands[i]));
    }
  }
  if (mode_move == mode_probe) return make_error(DeviceError::rejected, "modbus map: move and probe modes share a value");
  return {};
}

const char* to_string(ModbusAlarm alarm) noexcept {
  switch (alarm) {
    case ModbusAlarm::none: return "no alarm";
    case ModbusAlarm::outside_envelope: return "target outside the soft limits";
    case ModbusAlarm::probe_in_contact: return "probe in contact or move would collide with the part";
    case ModbusAlarm::not_homed: return "not homed";
    case ModbusAlarm::bad_request: return "bad request (unknown mode or zero feed)";
  }
  return "unknown alarm";
}

Result<void> encode_coordinate(const ModbusRegisterMap& map, double mm, std::uint16_t* dest) {
  const double counts = std::round(mm * map.units_per_mm);
  if (!std::isfinite(counts) || counts < static_cast<double>(std::numeric_limits<std::int32_t>::min()) ||
      counts > static_cast<double>(std::numeric_limits<std::int32_t>::max())) {
    return make_error(DeviceError::rejected, "coordinate " + std::to_string(mm) + " mm does not fit a 32-bit register pair");
  }
  const auto raw = static_cast<std::uint32_t>(static_cast<std::int32_t>(counts));
  const auto high = static_cast<std::uint16_t>(raw >> 16);
  const auto low = static_cast<std::uint16_t>(raw & 0xFFFFu);
  if (map.word_order == WordOrder::high_first) {
    dest[0] = high;
    dest[1] = low;
  } else {
    dest[0] = low;
    dest[1] = high;
  }
  return {};
}

double decode_coordinate(const ModbusRegisterMap& map, const std::uint16_t* src) noexcept {
  const std::uint32_t high = map.word_order == WordOrder::high_first ? src[0] : src[1];
  const std::uint32_t low = map.word_order == WordOrder::high_first ? src[1] : src[0];
  const auto counts = static_cast<std::int32_t>((high << 16) | low);
  return static_cast<double>(counts) / map.units_per_mm;
}

Result<std::uint16_t> encode_feed(const ModbusRegisterMap& map, double feed_mm_per_min) {
  const double counts = std::round(feed_mm_per_min * map.feed_scale);
  if (!std::isfinite(counts) || counts < 1 || counts > 65535) {
    return make_error(DeviceError::rejected, "feed " + std::to_string(feed_mm_per_min) +
                                                 " mm/min does not fit the feed register (1..65535 counts)");
  }
  return static_cast<std::uint16_t>(counts);
}

double decode_feed(const ModbusRegisterMap& map, std::uint16_t value) noexcept {
  return static_cast<double>(value) / map.feed_scale;
}

std::string modbus_exception_name(int code) {
  switch (code) {
    case 1: return "illegal function";
    case 2: return "illegal data address";
    case 3: return "illegal data value";
    case 4: return "server device failure";
    case 5: return "acknowledge";
    case 6: return "server device busy";
    case 7: return "negative acknowledge";
    case 8: return "memory parity error";
    case 10: return "gateway path unavailable";
    case 11: return "gateway target device failed to respond";
  }
  return "unknown exception";
}

}  // namespace lamina::drivers
