#pragma once
// laminad's configuration (DESIGN.md section 4.7): the TOML file loaded into
// plain values. Every option is checked at load; a bad one throws ConfigError
// naming the option ("scan.spacing") and the file line. Paths are resolved
// relative to the config file's folder.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "drivers/device.hpp"
#include "drivers/envelope.hpp"
#include "protocol/plan_validation.hpp"

namespace lamina::daemon {

/// A config error: "<file>:<line>: <table.key>: <what is wrong>".
class ConfigError : public std::runtime_error {
public:
  ConfigError(std::string file, std::size_t line, std::string option, std::string problem,
              bool beyond_machine = false);
  /// The value is well-formed but this machine cannot do it (outside the
  /// envelope, above the clearance height): the API answers 422, not 400.
  bool beyond_machine() const noexcept { return beyond_machine_; }
  const std::string& file() const noexcept { return file_; }
  std::size_t line() const noexcept { return line_; }      ///< 0 when not tied to a line
  const std::string& option() const noexcept { return option_; }  ///< "table.key", or "" for syntax errors
  const std::string& problem() const noexcept { return problem_; }

private:
  std::string file_, option_, problem_;
  std::size_t line_;
  bool beyond_machine_;
};

enum class DriverKind { sim, grbl, modbus, arm, ippdme };
enum class ModbusTransport { tcp, rtu };
enum class ScanStrategy { contour_follow, radial, trace };
const char* to_string(DriverKind d) noexcept;
const char* to_string(ModbusTransport t) noexcept;
const char* to_string(ScanStrategy s) noexcept;

struct DaemonConfig {
  std::string listen_host = "127.0.0.1";
  std::uint16_t listen_port = 8470;
  std::filesystem::path state_dir;   ///< absolute (resolved against the config folder)
  std::string log_level = "info";    ///< trace|debug|info|warn|error|critical|off
};

/// [http]: limits of the API server (beside the fixed keys).
struct HttpConfig {
  std::size_t max_body_bytes = 1 << 20;      ///< larger request bodies get 413
  std::size_t max_header_bytes = 16 * 1024;  ///< request line + headers; larger gets 431
  std::size_t max_connections = 64;          ///< viewer connections (HTTP and WebSocket); beyond, 503
  std::size_t max_operator_connections = 8;  ///< reserved for operator tokens; beyond, 503
  std::size_t max_unauthenticated_connections = 32;  ///< no valid token yet; when full, the oldest is closed
  std::size_t max_connections_per_address = 32;      ///< viewer + unauthenticated connections of one client address
  double header_timeout_s = 3;               ///< a connection without a valid token must send its whole header by then
  double request_timeout_s = 30;             ///< the whole body must arrive by then after the header
  double idle_timeout_s = 60;                ///< keep-alive wait for the next request
  double write_timeout_s = 60;               ///< to write one response (a slow mesh reader is closed)
  std::size_t event_history = 1024;          ///< WebSocket events kept for ?since=N
  std::size_t ws_queue_events = 1024;        ///< per-client backlog; a client that falls further behind is dropped
  double ws_idle_timeout_s = 60;             ///< a WebSocket with no traffic (pings answered) this long is closed
  std::size_t ws_max_incoming_bytes = 4096;  ///< largest message a WebSocket client may send (it has nothing to say)
};

struct AuthConfig {
  std::filesystem::path tokens_file;  ///< absolute; lines "<role> <sha256 hex>"
};

struct SerialConfig {
  std::string device = "/dev/ttyUSB0";  ///< resolved against the config folder when relative
  unsigned baud = 115200;
  unsigned data_bits = 8;               ///< 7 | 8
  char parity = 'N';                    ///< 'N' | 'E' | 'O'
  unsigned stop_bits = 1;               ///< 1 | 2
};

/// Modbus register map (DESIGN.md section 4.5 defaults). 32-bit values take
/// two registers starting at the given address, high word first.
struct ModbusRegisterMap {
  // holding registers
  std::uint16_t target_x = 0, target_y = 2, target_z = 4, feed = 6, mode = 7, command = 8;
  // input registers
  std::uint16_t status = 0, alarm_code = 1, move_sequence = 2;
  std::uint16_t actual_x = 3, actual_y = 5, actual_z = 7;
  std::uint16_t touch_x = 9, touch_y = 11, touch_z = 13;
  double counts_per_mm = 1000;   ///< position registers hold µm by default
  double feed_counts_per_mm_per_min = 1;  ///< feed register unit
};

struct ModbusConfig {
  ModbusTransport transport = ModbusTransport::tcp;
  std::string host = "127.0.0.1";
  std::uint16_t port = 1502;
  int unit = 1;                         ///< 1..247
  ModbusRegisterMap registers;
};

/// [machine.ippdme]: a CMM controller that speaks I++ DME (DESIGN.md section 4.8).
struct IppdmeConfig {
  std::string host = "127.0.0.1";
  std::uint16_t port = 1294;
  std::string tool;                     ///< FindTool/ChangeTool by this name; "" keeps the active tool
  double connect_timeout_s = 5;         ///< to connect and for each command that does not move
  double reply_timeout_s = 5;           ///< a command's '&' and '%' (motions: plus their own time)
};

struct MachineConfig {
  drivers::MachineKind kind = drivers::MachineKind::table;
  DriverKind driver = DriverKind::sim;
  drivers::Envelope envelope{{0, 0, 0}, {300, 300, 200}};
  double travel_feed_mm_per_min = 3000;
  double clearance_z = 150;             ///< mm, machine z of moves between contours
  double timeout_s = 30;                ///< bound of one device operation
  bool home_on_start = true;            ///< home before the first level of a scan
  SerialConfig serial;
  ModbusConfig modbus;
  IppdmeConfig ippdme;
};

struct ProbeConfig {
  double stylus_radius = 1.0;   ///< mm
  double approach = 5.0;        ///< mm before the expected surface
  double search = 5.0;          ///< mm beyond it
  double retract = 2.0;         ///< mm
  double touch_feed_mm_per_min = 300;
};

struct ScanConfig {
  drivers::Vec3 normal{0, 0, 1};        ///< unit (normalised at load)
  double z_min = 1.0, z_max = 80.0;     ///< level coordinates along normal, mm
  std::optional<double> spacing;        ///< exactly one of spacing and levels is set
  std::optional<int> levels;
  ScanStrategy strategy = ScanStrategy::contour_follow;
  double point_spacing = 2.0;           ///< mm along a contour
  double region_min[2] = {0, 0};        ///< in-plane search area (plane frame coordinates)
  double region_max[2] = {300, 300};
  bool adaptive = true;
  int max_refine_depth = 3;
  double gap_factor = 3.0;              ///< a gap longer than gap_factor * point_spacing splits a contour
  double outlier_distance = 0;          ///< mm off the line of its neighbours = spike; 0 = 1.5 * point_spacing
  bool curvature_spacing = false;       ///< step along a contour by its curvature: shorter where it bends, longer where straight
  double min_feature = 6.0;             ///< mm: every section piece at least this wide in the region is found on its level
};

struct SimConfig {
  std::string object = "sphere:25";    ///< primitive, or a mesh path (resolved against the config folder)
  double scale = 1.0;
  drivers::Vec3 place{150, 150, 0};
  double noise = 0.002;                 ///< mm, one sigma
  std::uint64_t seed = 1;
  std::string faults;                   ///< sim/fault_spec.hpp syntax
  double time_scale = 0;                ///< machine time K times faster than real; 0 = do not wait
  std::size_t object_line = 0;          ///< line of sim.object, for errors found after parsing
};

struct Config {
  std::filesystem::path source;         ///< the file it came from (absolute)
  DaemonConfig daemon;
  HttpConfig http;
  AuthConfig auth;
  MachineConfig machine;
  ProbeConfig probe;
  ScanConfig scan;
  SimConfig sim;
  bool has_sim_table = false;           ///< [sim] was present
};

/// Parses config text; `source` names the file in errors and anchors
/// relative paths. Does no I/O. Throws ConfigError.
Config parse_config(std::string_view text, const std::filesystem::path& source);

/// Reads and parses a file; also checks that a [sim] object mesh file exists.
Config load_config(const std::filesystem::path& file);

/// What a ConfigError from apply_plan names as its file.
inline constexpr const char* k_plan_source = "request body";

/// The [scan] settings of a plan posted to the API: `config`'s [scan] with
/// the fields `plan` names read by the same code as the config file's [scan]
/// table, so the same limits hold and the errors read the same, with the
/// body's line: "request body:2: scan.levels: must be in [2, 100000] (got 1)".
/// A field the plan leaves out keeps its configured value. Throws ConfigError.
ScanConfig apply_plan(const Config& config, const protocol::PlanRequest& plan);

}  // namespace lamina::daemon
