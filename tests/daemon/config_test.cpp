#include "daemon/config.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace lamina::daemon {
namespace {

const std::filesystem::path k_source = "/etc/lamina/test.toml";

/// Parses `text` and checks that it fails naming `option` at `line`, with
/// `fragment` in the message.
void expect_error(const std::string& text, const std::string& option, std::size_t line,
                  const std::string& fragment = "") {
  try {
    (void)parse_config(text, k_source);
    ADD_FAILURE() << "expected an error for " << option << " in:\n" << text;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.option(), option) << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(k_source.string() + ":" + std::to_string(line) + ": "), std::string::npos)
        << e.what();
  }
}

TEST(Config, EveryExampleInConfigFolderLoads) {
  std::size_t count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::filesystem::path(LAMINA_SOURCE_DIR) / "config")) {
    if (entry.path().extension() != ".toml") continue;
    ++count;
    try {
      const Config c = load_config(entry.path());
      EXPECT_TRUE(c.machine.envelope.contains({c.scan.region_min[0], c.scan.region_min[1], c.machine.envelope.min.z}) ||
                  c.scan.normal.z != 1)
          << entry.path();
    } catch (const ConfigError& e) {
      ADD_FAILURE() << e.what();
    }
  }
  EXPECT_GE(count, 7u);  // demo plus one per machine kind (docs/ARCHITECTURE.md, folders)
}

TEST(Config, DemoRunsTheInProcessSimOnAPartOfAboutOneHundredMillimetres) {
  const Config c = load_config(std::filesystem::path(LAMINA_SOURCE_DIR) / "config/demo.toml");
  EXPECT_EQ(c.machine.driver, DriverKind::sim);
  EXPECT_EQ(c.sim.object, "sphere:40");
  EXPECT_EQ(c.daemon.listen_port, 8470);
}

TEST(Config, EmptyFileGivesTheDocumentedDefaults) {
  const Config c = parse_config("", k_source);
  EXPECT_EQ(c.daemon.listen_host, "127.0.0.1");
  EXPECT_EQ(c.daemon.listen_port, 8470);
  EXPECT_EQ(c.daemon.state_dir, std::filesystem::path("/etc/lamina/state"));
  EXPECT_EQ(c.auth.tokens_file, std::filesystem::path("/etc/lamina/tokens"));
  EXPECT_EQ(c.machine.kind, drivers::MachineKind::table);
  EXPECT_EQ(c.machine.driver, DriverKind::sim);
  EXPECT_EQ(c.machine.envelope.max.x, 300);
  ASSERT_TRUE(c.scan.spacing);
  EXPECT_FALSE(c.scan.levels);
  EXPECT_EQ(*c.scan.spacing, 2.0);
  EXPECT_EQ(c.scan.strategy, ScanStrategy::contour_follow);
  EXPECT_EQ(c.scan.region_max[1], 300);  // default region: the envelope
  EXPECT_EQ(c.machine.modbus.registers.command, 8);
  EXPECT_EQ(c.machine.modbus.registers.touch_z, 13);
}

TEST(Config, PathsAreRelativeToTheConfigFile) {
  const Config c = parse_config(
      "[daemon]\nstate_dir = \"../var/scans\"\n[auth]\ntokens_file = \"/abs/tokens\"\n"
      "[machine]\ndriver = \"grbl\"\n[machine.serial]\ndevice = \"pty/grbl\"\n[sim]\nobject = \"parts/a.off\"\n",
      "/home/u/cfg/x.toml");
  EXPECT_EQ(c.daemon.state_dir, std::filesystem::path("/home/u/var/scans"));
  EXPECT_EQ(c.auth.tokens_file, std::filesystem::path("/abs/tokens"));
  EXPECT_EQ(c.machine.serial.device, "/home/u/cfg/pty/grbl");
  EXPECT_EQ(c.sim.object, "/home/u/cfg/parts/a.off");
}

TEST(Config, MissingMeshFileIsReportedAtLoad) {
  const auto dir = std::filesystem::temp_directory_path() / "lamina_config_test";
  std::filesystem::create_directories(dir);
  const auto file = dir / "m.toml";
  std::ofstream(file) << "# a part\n[sim]\nobject = \"no-such-part.off\"\n";
  try {
    (void)load_config(file);
    ADD_FAILURE() << "expected an error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.option(), "sim.object");
    EXPECT_EQ(e.line(), 3u);
  }
  EXPECT_THROW((void)load_config(dir / "absent.toml"), ConfigError);
  std::filesystem::remove_all(dir);
}

TEST(Config, SyntaxErrorsGiveTheLine) {
  try {
    (void)parse_config("[scan]\nz_min = 1\nz_max = = 3\n", k_source);
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 3u) << e.what();
  }
}

TEST(Config, TypesAreChecked) {
  expect_error("[scan]\nspacing = \"2\"\n", "scan.spacing", 2, "must be a number");
  expect_error("[scan]\nadaptive = 1\n", "scan.adaptive", 2, "true or false");
  expect_error("\n[scan]\nlevels = 4.5\n", "scan.levels", 3, "integer");
  expect_error("[machine]\nenvelope_min = [0, 0]\n", "machine.envelope_min", 2, "array of 3");
  expect_error("[machine]\nenvelope_min = [0, \"a\", 0]\n", "machine.envelope_min", 2, "number");
  expect_error("[daemon]\nlisten = 8470\n", "daemon.listen", 2, "string");
  expect_error("scan = 3\n", "scan", 1, "table");
  expect_error("[machine]\nserial = 3\n", "machine.serial", 2, "table");
  expect_error("[scan]\nz_min = nan\n", "scan.z_min", 2, "finite");
}

TEST(Config, RangesAreChecked) {
  expect_error("[probe]\nstylus_radius = -1\n", "probe.stylus_radius", 2, "in [0, 50]");
  expect_error("[probe]\ntouch_feed = 0\n", "probe.touch_feed", 2);
  expect_error("[scan]\nspacing = 0\n", "scan.spacing", 2, "> 0");
  expect_error("[scan]\nspacing = 100\n", "scan.spacing", 2, "larger than the range");
  expect_error("[scan]\nlevels = 1\n", "scan.levels", 2, "[2, 100000]");
  expect_error("[scan]\nmax_refine_depth = 11\n", "scan.max_refine_depth", 2);
  expect_error("[machine.modbus]\nunit = 0\n", "machine.modbus.unit", 2);
  expect_error("[machine.modbus]\nport = 70000\n", "machine.modbus.port", 2);
  expect_error("[machine]\ndriver = \"grbl\"\n[machine.serial]\nbaud = 12345\n", "machine.serial.baud", 4,
               "unsupported baud");
  expect_error("[sim]\nnoise = -0.1\n", "sim.noise", 2);
  expect_error("[sim]\nseed = -1\n", "sim.seed", 2);
  expect_error("[http]\nmax_body_bytes = 10\n", "http.max_body_bytes", 2);
}

TEST(Config, EveryServerLimitIsInTheHttpTable) {
  const Config config = parse_config(
      "[http]\nmax_body_bytes = 2048\nmax_header_bytes = 4096\nmax_connections = 8\nheader_timeout_s = 1.5\n"
      "request_timeout_s = 2\nidle_timeout_s = 3\nwrite_timeout_s = 4\nevent_history = 16\n"
      "ws_queue_events = 32\nws_idle_timeout_s = 5\nmax_operator_connections = 3\n"
      "max_unauthenticated_connections = 6\nmax_connections_per_address = 7\nws_max_incoming_bytes = 512\n",
      "t.toml");
  EXPECT_EQ(config.http.max_body_bytes, 2048u);
  EXPECT_EQ(config.http.max_header_bytes, 4096u);
  EXPECT_EQ(config.http.max_connections, 8u);
  EXPECT_EQ(config.http.header_timeout_s, 1.5);
  EXPECT_EQ(config.http.request_timeout_s, 2);
  EXPECT_EQ(config.http.idle_timeout_s, 3);
  EXPECT_EQ(config.http.write_timeout_s, 4);
  EXPECT_EQ(config.http.event_history, 16u);
  EXPECT_EQ(config.http.ws_queue_events, 32u);
  EXPECT_EQ(config.http.ws_idle_timeout_s, 5);
  EXPECT_EQ(config.http.max_operator_connections, 3u);
  EXPECT_EQ(config.http.max_unauthenticated_connections, 6u);
  EXPECT_EQ(config.http.max_connections_per_address, 7u);
  EXPECT_EQ(config.http.ws_max_incoming_bytes, 512u);
  expect_error("[http]\nmax_operator_connections = 0\n", "http.max_operator_connections", 2);
  expect_error("[http]\nheader_timeout_s = 0\n", "http.header_timeout_s", 2, "in [0.1, 3600]");
  expect_error("[http]\nmax_header_bytes = 10\n", "http.max_header_bytes", 2);
  expect_error("[http]\nws_queue_events = 1\n", "http.ws_queue_events", 2);
  expect_error("[http]\nidle_timeout = 5\n", "http.idle_timeout", 2);  // unknown key: the unit is in the name
}

TEST(Config, EnumValuesAreCheckedWithASuggestion) {
  expect_error("[scan]\nstrategy = \"contour_follow\"\n", "scan.strategy", 2, "did you mean 'contour-follow'?");
  expect_error("[machine]\ndriver = \"grbll\"\n", "machine.driver", 2, "did you mean 'grbl'?");
  expect_error("[machine]\nkind = \"robot\"\n", "machine.kind", 2, "table | arm");
  expect_error("[machine.modbus]\ntransport = \"udp\"\n", "machine.modbus.transport", 2, "tcp | rtu");
  expect_error("[daemon]\nlog_level = \"verbose\"\n", "daemon.log_level", 2, "unknown log level");
}

TEST(Config, UnknownKeysAndTablesAreErrors) {
  expect_error("[scan]\nz_min = 1\nspaceing = 2\n", "scan.spaceing", 3, "did you mean 'spacing'?");
  expect_error("[scna]\nz_min = 1\n", "scna", 1, "did you mean 'scan'?");
  expect_error("listen = \"a:1\"\n", "listen", 1, "outside any table");
  expect_error("[machine.modbus.registers]\ntarget_w = 3\n", "machine.modbus.registers.target_w", 2,
               "did you mean 'target_");
  expect_error("[probe]\nfrobnicate = 1\n", "probe.frobnicate", 2, "unknown option");
}

TEST(Config, EnvelopeMinMustBeBelowMax) {
  expect_error("[machine]\nenvelope_min = [0, 0, 0]\nenvelope_max = [300, 0, 200]\n", "machine.envelope_max", 3,
               "on Y");
}

TEST(Config, ClearanceMustBeInsideTheEnvelopeAndAboveTheTopLevel) {
  expect_error("[machine]\nclearance_z = 250\n", "machine.clearance_z", 2, "inside the envelope");
  expect_error("[machine]\nclearance_z = 50\n[scan]\nz_max = 60\n", "machine.clearance_z", 4, "above scan.z_max");
}

TEST(Config, LevelRangeMustBeInsideTheEnvelope) {
  expect_error("[scan]\nz_min = -1\n", "scan.z_min", 2, "outside the envelope");
  expect_error("[machine]\nclearance_z = 199\n[scan]\nz_max = 201\n", "scan.z_max", 4, "outside the envelope");
  expect_error("[scan]\nz_min = 10\nz_max = 10\n", "scan.z_max", 3, "must exceed z_min");
}

TEST(Config, RegionMustBeInsideTheEnvelope) {
  expect_error("[scan]\nregion_min = [-5, 0]\n", "scan.region_min", 2, "outside the envelope on X");
  expect_error("[scan]\nregion_max = [300, 301]\n", "scan.region_max", 2, "outside the envelope on Y");
  expect_error("[scan]\nregion_min = [100, 100]\nregion_max = [100, 200]\n", "scan.region_max", 3, "must exceed");
}

TEST(Config, SpacingXorLevels) {
  expect_error("[scan]\nspacing = 2\nlevels = 40\n", "scan.levels", 3, "not both");
  const Config c = parse_config("[scan]\nlevels = 40\n", k_source);
  ASSERT_TRUE(c.scan.levels);
  EXPECT_EQ(*c.scan.levels, 40);
  EXPECT_FALSE(c.scan.spacing);
}

TEST(Config, NormalIsNonZeroAndNormalised) {
  expect_error("[scan]\nnormal = [0, 0, 0]\n", "scan.normal", 2, "non-zero");
  const Config c = parse_config("[scan]\nnormal = [0, 3, 4]\nz_min = 1\nz_max = 80\n", k_source);
  EXPECT_DOUBLE_EQ(c.scan.normal.y, 0.6);
  EXPECT_DOUBLE_EQ(c.scan.normal.z, 0.8);
}

TEST(Config, TiltedNormalChecksTheLevelRangeOfTheEnvelope) {
  // Along x, the envelope spans levels [0, 300].
  EXPECT_NO_THROW((void)parse_config("[scan]\nnormal = [1, 0, 0]\nz_min = 10\nz_max = 290\n", k_source));
  expect_error("[scan]\nnormal = [1, 0, 0]\nz_min = 10\nz_max = 310\n", "scan.z_max", 4, "levels span [0, 300]");
}

TEST(Config, DriverNeedsItsTables) {
  expect_error("[machine]\ndriver = \"grbl\"\n", "machine.serial", 2, "needs a [machine.serial]");
  expect_error("[machine]\ndriver = \"modbus\"\n[machine.modbus]\ntransport = \"rtu\"\n", "machine.serial", 2,
               "over rtu");
  EXPECT_NO_THROW((void)parse_config("[machine]\ndriver = \"modbus\"\n", k_source));
}

TEST(Config, KindDriverAndStrategyAgree) {
  expect_error("[machine]\ndriver = \"arm\"\n", "machine.driver", 2, "kind = \"arm\"");
  expect_error("[machine]\nkind = \"arm\"\ndriver = \"grbl\"\n", "machine.kind", 2);
  expect_error("[machine]\nkind = \"arm\"\n", "scan.strategy", 1, "\"trace\"");
  expect_error("[scan]\nstrategy = \"trace\"\n", "scan.strategy", 2, "for arms");
  const Config c = parse_config("[machine]\nkind = \"arm\"\n[scan]\nstrategy = \"trace\"\n", k_source);
  EXPECT_EQ(c.scan.strategy, ScanStrategy::trace);
}

TEST(Config, ListenIsHostColonPort) {
  expect_error("[daemon]\nlisten = \"localhost\"\n", "daemon.listen", 2, "HOST:PORT");
  expect_error("[daemon]\nlisten = \"localhost:-1\"\n", "daemon.listen", 2, "[0, 65535]");
  expect_error("[daemon]\nlisten = \"localhost:99999\"\n", "daemon.listen", 2, "[0, 65535]");
  const Config c = parse_config("[daemon]\nlisten = \"[::1]:9000\"\n", k_source);
  EXPECT_EQ(c.daemon.listen_host, "::1");
  EXPECT_EQ(c.daemon.listen_port, 9000);
}

TEST(Config, ModbusRegisterMapIsOverridableAndChecked) {
  const Config c = parse_config("[machine.modbus.registers]\ntarget_x = 100\ncounts_per_mm = 10000\n", k_source);
  EXPECT_EQ(c.machine.modbus.registers.target_x, 100);
  EXPECT_EQ(c.machine.modbus.registers.counts_per_mm, 10000);
  // target_y (2 registers at 2..3) collides with target_x moved to 3.
  expect_error("[machine.modbus.registers]\ntarget_x = 3\n", "machine.modbus.registers.target_y", 1, "overlaps");
  expect_error("[machine.modbus.registers]\ntarget_x = 65535\n", "machine.modbus.registers.target_x", 2);
  // Holding and input registers are separate banks: the same address is fine.
  EXPECT_NO_THROW((void)parse_config("[machine.modbus.registers]\nstatus = 50\ntarget_x = 50\n", k_source));
}

TEST(Config, IppdmeKeysAndTheirDefaults) {
  const Config defaults = parse_config("[machine]\ndriver = \"ippdme\"\n", k_source);
  EXPECT_EQ(defaults.machine.driver, DriverKind::ippdme);
  EXPECT_EQ(defaults.machine.ippdme.host, "127.0.0.1");
  EXPECT_EQ(defaults.machine.ippdme.port, 1294);
  EXPECT_EQ(defaults.machine.ippdme.tool, "");
  const Config c = parse_config(
      "[machine]\ndriver = \"ippdme\"\n[machine.ippdme]\nhost = \"cmm.lab\"\nport = 4711\ntool = \"Probe_1mm\"\n"
      "connect_timeout_s = 2\nreply_timeout_s = 8\n",
      k_source);
  EXPECT_EQ(c.machine.ippdme.host, "cmm.lab");
  EXPECT_EQ(c.machine.ippdme.port, 4711);
  EXPECT_EQ(c.machine.ippdme.tool, "Probe_1mm");
  EXPECT_EQ(c.machine.ippdme.connect_timeout_s, 2);
  EXPECT_EQ(c.machine.ippdme.reply_timeout_s, 8);
  expect_error("[machine.ippdme]\nport = 0\n", "machine.ippdme.port", 2);
  expect_error("[machine.ippdme]\nhost = \"\"\n", "machine.ippdme.host", 2);
  expect_error("[machine.ippdme]\nreply_timeout_s = 0\n", "machine.ippdme.reply_timeout_s", 2);
  expect_error("[machine.ippdme]\ntol = \"x\"\n", "machine.ippdme.tol", 2, "did you mean 'tool'");
  expect_error("[machine]\ndriver = \"ipp\"\n", "machine.driver", 2, "ippdme");
}

TEST(Config, SimPartAndFaultsUseTheSimulatorsParsers) {
  expect_error("[sim]\nobject = \"sphere:-3\"\n", "sim.object", 2, "positive");
  expect_error("[sim]\nfaults = \"drop=2\"\n", "sim.faults", 2);
  expect_error("[sim]\nplace = [150, 150, 500]\n", "sim.place", 2, "inside the machine envelope");
  const Config c = parse_config("[sim]\nfaults = \"miss=0.1\"\ntime_scale = 50\nseed = 7\n", k_source);
  EXPECT_EQ(c.sim.faults, "miss=0.1");
  EXPECT_EQ(c.sim.time_scale, 50);
  EXPECT_EQ(c.sim.seed, 7u);
}

TEST(Config, PointSpacingMustFitTheRegion) {
  expect_error("[scan]\nregion_min = [0, 0]\nregion_max = [10, 10]\npoint_spacing = 20\n", "scan.point_spacing", 4);
}

}  // namespace
}  // namespace lamina::daemon
