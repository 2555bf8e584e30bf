// lamina-sim: emulates a CMM or arm probing a part (DESIGN.md section 4.1).
// main only parses the command line, builds the part and the machine, and
// hands them to the emulator of the chosen protocol until SIGINT / SIGTERM.

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include <boost/program_options.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "lamina/version.hpp"
#include "sim/arm_emulator.hpp"
#include "sim/fault_spec.hpp"
#include "sim/grbl_emulator.hpp"
#include "sim/ippdme_emulator.hpp"
#include "sim/machine.hpp"
#include "sim/modbus_emulator.hpp"
#include "sim/part.hpp"
#include "sim/option_values.hpp"
#include "sim/part_spec.hpp"

namespace {

constexpr const char* k_usage =
    "usage: lamina-sim --object MESH [--scale S] [--place X,Y,Z]\n"
    "                  --protocol grbl|modbus-tcp|modbus-rtu|arm|ippdme (--pty LINK | --listen HOST:PORT)\n"
    "                  [--stylus-radius R] [--noise SIGMA] [--seed N] [--fault SPEC]\n"
    "                  [--time-scale K] [--trace-levels FROM:TO:STEP] [--allow-open] [--shaft-check]\n"
    "                  [--envelope X0,Y0,Z0,X1,Y1,Z1] [--dme-version V] [--dme-quirks LIST]\n"
    "                  [--log-level LEVEL]\n"
    "\n"
    "Emulates a machine probing the part MESH (an OFF/PLY/STL/OBJ file, or a primitive:\n"
    "sphere:R, box:X,Y,Z, cylinder:R,H, torus:R,r, double-torus:R,r; mm).\n"
    "Prints one line \"lamina-sim: serving PROTOCOL on ENDPOINT\" on stdout when ready,\n"
    "then serves until SIGINT or SIGTERM, and then prints \"lamina-sim: machine time T s, N refused moves\".\n"
    "\n"
    "  --object MESH          the part (required)\n"
    "  --scale S              scale the part by S (default 1)\n"
    "  --place X,Y,Z          put the part's bounding-box bottom centre here, mm (default 150,150,0)\n"
    "  --protocol P           grbl (GRBL 1.1), modbus-tcp, modbus-rtu, arm (DESIGN.md 4.4-4.6),\n"
    "                         ippdme (an I++ DME server, a CMM controller; DESIGN.md 4.8)\n"
    "  --pty LINK             serve on a pseudo-terminal; LINK becomes a symlink to it\n"
    "  --listen HOST:PORT     serve on TCP (grbl, arm, modbus-tcp, ippdme; default port 1502 for\n"
    "                         modbus-tcp, 1294 for ippdme)\n"
    "  --stylus-radius R      stylus ball radius, mm (default 1)\n"
    "  --noise SIGMA          Gaussian noise on each touch, mm one sigma (default 0)\n"
    "  --seed N               seeds noise, faults and the arm operator (default 1)\n"
    "  --fault SPEC           inject faults (below)\n"
    "  --time-scale K         machine time runs K times faster than real time (default 1)\n"
    "  --trace-levels F:T:S   arm: the operator traces the levels z = F, F+S, ... <= T, mm\n"
    "  --allow-open           accept a mesh that does not bound a volume\n"
    "  --shaft-check          refuse moves that drive the vertical stylus shaft into the part\n"
    "  --envelope ...         machine travel, mm (default 0,0,0,300,300,200)\n"
    "  --dme-version V        ippdme: what GetDMEVersion answers (default 1.4.3); 1.4 or 1.3: error\n"
    "                         0501 (no GetDMEVersion) and the 1.4 form of ScanInPlaneEndIsSphere\n"
    "  --dme-quirks LIST      ippdme: behave as other servers do, any of lf (LF line ends),\n"
    "                         reordered (a point's items in another order), unquoted (error\n"
    "                         strings), events (E0000 position reports while moving), slow-ack\n"
    "                         ('&' 20 ms late, a command before it is error 0008)\n"
    "  --log-level LEVEL      trace|debug|info|warn|error|off, on stderr (default info)\n"
    "  --help                 show this text\n"
    "  --version              show the version\n"
    "\n";

std::atomic<bool> g_stop{false};

extern "C" void on_signal(int) { g_stop = true; }

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct CommandLine {
  std::string object, protocol, pty, listen, fault_text, log_level = "info", dme_version = "1.4.3", dme_quirks;
  double scale = 1, stylus_radius = 1, noise = 0, time_scale = 1;
  lamina::sim::Vec3 place{150, 150, 0};
  std::uint64_t seed = 1;
  std::optional<std::vector<double>> trace_levels;
  std::vector<double> envelope{0, 0, 0, 300, 300, 200};
  bool allow_open = false, shaft_check = false;
};

CommandLine parse(int argc, char** argv) {
  namespace po = boost::program_options;
  CommandLine c;
  // Values are read as text and checked below, so each error names the
  // option and says what it needs.
  std::string scale, place, stylus_radius, noise, seed, time_scale, trace_levels, envelope;
  po::options_description options;
  options.add_options()                                  //
      ("object", po::value(&c.object))                  //
      ("scale", po::value(&scale))                      //
      ("place", po::value(&place))                      //
      ("protocol", po::value(&c.protocol))              //
      ("pty", po::value(&c.pty))                        //
      ("listen", po::value(&c.listen))                  //
      ("stylus-radius", po::value(&stylus_radius))      //
      ("noise", po::value(&noise))                      //
      ("seed", po::value(&seed))                        //
      ("fault", po::value(&c.fault_text))               //
      ("time-scale", po::value(&time_scale))            //
      ("trace-levels", po::value(&trace_levels))        //
      ("envelope", po::value(&envelope))                //
      ("allow-open", po::bool_switch(&c.allow_open))    //
      ("shaft-check", po::bool_switch(&c.shaft_check))  //
      ("log-level", po::value(&c.log_level))            //
      ("dme-version", po::value(&c.dme_version))        //
      ("dme-quirks", po::value(&c.dme_quirks));
  po::variables_map values;
  try {
    // Whole option names only, as the other command lines: --obj is no --object.
    const int style = po::command_line_style::default_style & ~po::command_line_style::allow_guessing;
    po::store(po::command_line_parser(argc, argv).options(options).style(style).run(), values);
    po::notify(values);
  } catch (const po::error& e) {
    throw UsageError(std::string(e.what()) + " (try --help)");
  }
  const auto given = [&](const char* name) { return values.count(name) > 0; };
  if (given("scale")) {
    c.scale = lamina::sim::option_number("--scale", scale);
    if (!(c.scale > 0)) throw UsageError("--scale must be positive");
  }
  if (given("place")) {
    const auto v = lamina::sim::option_numbers("--place", place, ',', 3);
    c.place = {v[0], v[1], v[2]};
  }
  if (given("protocol") && c.protocol != "grbl" && c.protocol != "modbus-tcp" && c.protocol != "modbus-rtu" &&
      c.protocol != "arm" && c.protocol != "ippdme")
    throw UsageError("--protocol: '" + c.protocol + "' is not one of grbl, modbus-tcp, modbus-rtu, arm, ippdme");
  if (given("stylus-radius")) {
    c.stylus_radius = lamina::sim::option_number("--stylus-radius", stylus_radius);
    if (!(c.stylus_radius > 0)) throw UsageError("--stylus-radius must be positive");
  }
  if (given("noise")) {
    c.noise = lamina::sim::option_number("--noise", noise);
    if (c.noise < 0) throw UsageError("--noise must not be negative");
  }
  if (given("seed")) {
    const double s = lamina::sim::option_number("--seed", seed);
    if (s < 0 || s != std::floor(s)) throw UsageError("--seed must be a non-negative integer");
    c.seed = static_cast<std::uint64_t>(s);
  }
  if (given("time-scale")) {
    c.time_scale = lamina::sim::option_number("--time-scale", time_scale);
    if (!(c.time_scale > 0)) throw UsageError("--time-scale must be positive");
  }
  if (given("trace-levels")) {
    auto v = lamina::sim::option_numbers("--trace-levels", trace_levels, ':', 3);
    if (!(v[2] > 0) || v[1] < v[0]) throw UsageError("--trace-levels: need FROM <= TO and STEP > 0");
    c.trace_levels = v;
  }
  if (given("envelope")) {
    c.envelope = lamina::sim::option_numbers("--envelope", envelope, ',', 6);
    if (!(c.envelope[0] < c.envelope[3] && c.envelope[1] < c.envelope[4] && c.envelope[2] < c.envelope[5]))
      throw UsageError("--envelope: each minimum must be below its maximum");
  }
  if (given("dme-version") &&
      (c.dme_version.empty() || c.dme_version.find_first_not_of("0123456789.") != std::string::npos))
    throw UsageError("--dme-version: '" + c.dme_version + "' is not a version like 1.4.3");
  if (c.object.empty()) throw UsageError("--object is required (try --help)");
  if (c.protocol.empty()) throw UsageError("--protocol is required (try --help)");
  if (c.pty.empty() == c.listen.empty()) throw UsageError("give exactly one of --pty LINK or --listen HOST:PORT");
  if (c.protocol == "modbus-rtu" && c.pty.empty()) throw UsageError("--protocol modbus-rtu needs --pty LINK");
  if (c.protocol == "modbus-tcp" && !c.pty.empty()) throw UsageError("--protocol modbus-tcp needs --listen HOST:PORT");
  if (c.protocol == "ippdme" && !c.pty.empty()) throw UsageError("--protocol ippdme needs --listen HOST:PORT (TCP)");
  if (c.protocol != "ippdme" && (c.dme_version != "1.4.3" || !c.dme_quirks.empty()))
    throw UsageError("--dme-version and --dme-quirks are for --protocol ippdme");
  if (c.protocol == "arm" && !c.trace_levels) throw UsageError("--protocol arm needs --trace-levels FROM:TO:STEP");
  return c;
}

std::pair<std::string, int> split_listen(const std::string& text, int default_port) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) return {text, default_port};
  const double port = lamina::sim::option_number("--listen", text.substr(colon + 1));
  if (port < 0 || port > 65535 || port != std::floor(port)) throw UsageError("--listen: bad port in '" + text + "'");
  return {text.substr(0, colon), static_cast<int>(port)};
}

void announce(const std::string& protocol, const std::string& endpoint) {
  std::printf("lamina-sim: serving %s on %s\n", protocol.c_str(), endpoint.c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace lamina::sim;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(k_usage, stdout);
      std::fputs(k_fault_spec_help, stdout);
      return 0;
    }
    if (arg == "--version") {
      std::printf("lamina-sim %s\n", lamina::k_version);
      return 0;
    }
  }
  CommandLine c;
  FaultSpec faults;
  try {
    c = parse(argc, argv);
    faults = parse_fault_spec(c.fault_text);
    (void)parse_part_spec(c.object);
    (void)parse_ippdme_quirks(c.dme_quirks);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lamina-sim: %s\n", e.what());
    return 2;
  }

  auto log = spdlog::stderr_color_mt("lamina-sim");
  log->set_level(spdlog::level::from_str(c.log_level));

  std::shared_ptr<const Part> part;
  try {
    PartOptions po;
    po.scale = c.scale;
    po.place = c.place;
    po.allow_open = c.allow_open;
    po.logger = log;
    part = Part::load(c.object, po);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lamina-sim: %s\n", e.what());
    return 2;
  }

  MachineOptions mo;
  mo.envelope = {{c.envelope[0], c.envelope[1], c.envelope[2]}, {c.envelope[3], c.envelope[4], c.envelope[5]}};
  mo.home_position = {c.envelope[0], c.envelope[1], c.envelope[5]};
  mo.stylus_radius_mm = c.stylus_radius;
  mo.noise_sigma_mm = c.noise;
  mo.seed = c.seed;
  mo.check_shaft = c.shaft_check;
  mo.missed_touch_probability = faults.miss_probability;
  mo.false_touch_probability = faults.false_touch_probability;
  mo.require_homing = false;  // each protocol enforces its own homing lock (GRBL: $H or $X)
  Machine machine(part, mo);

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  lamina::drivers::Result<void> result;
  try {
    if (c.protocol == "grbl") {
      GrblEmulatorOptions o;
      o.pty_link = c.pty;
      if (c.pty.empty()) std::tie(o.host, o.port) = split_listen(c.listen, 0);
      o.faults = faults;
      o.time_scale = c.time_scale;
      o.seed = c.seed;
      o.on_ready = [&](const std::string& endpoint) { announce("grbl", endpoint); };
      result = run_grbl_emulator(machine, o, log, g_stop);
    } else if (c.protocol == "arm") {
      ArmEmulatorOptions o;
      o.pty_link = c.pty;
      if (c.pty.empty()) std::tie(o.host, o.port) = split_listen(c.listen, 0);
      o.from_z_mm = (*c.trace_levels)[0];
      o.to_z_mm = (*c.trace_levels)[1];
      o.step_z_mm = (*c.trace_levels)[2];
      o.faults = faults;
      o.time_scale = c.time_scale;
      o.seed = c.seed;
      o.on_ready = [&](const std::string& endpoint) { announce("arm", endpoint); };
      result = run_arm_emulator(machine, o, log, g_stop);
    } else if (c.protocol == "ippdme") {
      IppdmeEmulatorOptions o;
      std::tie(o.host, o.port) = split_listen(c.listen, 1294);
      o.faults = faults;
      o.time_scale = c.time_scale;
      o.seed = c.seed;
      o.version = c.dme_version;
      o.quirks = parse_ippdme_quirks(c.dme_quirks);
      o.on_ready = [&](const std::string& endpoint) { announce("ippdme", endpoint); };
      result = run_ippdme_emulator(machine, o, log, g_stop);
    } else {
      ModbusEmulatorOptions o;
      o.transport = c.protocol == "modbus-tcp" ? ModbusTransport::tcp : ModbusTransport::rtu;
      if (o.transport == ModbusTransport::tcp) std::tie(o.host, o.port) = split_listen(c.listen, 1502);
      o.pty_link = c.pty;
      o.faults = faults;
      o.time_scale = c.time_scale;
      o.seed = c.seed;
      o.on_ready = [&](const std::string& endpoint) { announce(c.protocol, endpoint); };
      result = run_modbus_emulator(machine, o, log, g_stop);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lamina-sim: %s\n", e.what());
    return 2;
  }
  // What the run cost the machine, for whoever timed it (tests/scenarios/e2e_scan.sh).
  std::printf("lamina-sim: machine time %.3f s, %llu refused moves\n", machine.machine_time_s(),
              static_cast<unsigned long long>(machine.refused_moves()));
  std::fflush(stdout);
  if (!result) {
    std::fprintf(stderr, "lamina-sim: %s\n", result.error().message.c_str());
    return 1;
  }
  return 0;
}
