// laminactl: the technician's command-line client of laminad (DESIGN.md section 4.1).

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <typeinfo>
#include <vector>

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>

#include "lamina/version.hpp"
#include "protocol/client.hpp"
#include "protocol/events.hpp"
#include "protocol/level.hpp"
#include "protocol/role.hpp"
#include "protocol/status.hpp"
#include "protocol/tokens.hpp"

namespace {

using lamina::protocol::ClientError;
using lamina::protocol::ClientOptions;
using lamina::protocol::HttpReply;
using nlohmann::json;

constexpr const char* k_usage =
    "usage: laminactl [--url URL] [--token T] COMMAND\n"
    "\n"
    "commands:\n"
    "  status [--json]                 scan state, levels, hits, device\n"
    "  scan start [--config FILE]      start a scan (operator); FILE holds the plan as JSON\n"
    "                                  (fields of the [scan] config table), else the configured plan\n"
    "  pause | resume | abort          control the running scan (operator)\n"
    "  machine home | machine stop     home the machine, stop all motion (operator)\n"
    "  mesh [--format ply|stl|obj|off] -o FILE   fetch the current skin (default ply)\n"
    "  watch                           follow the scan, a progress bar per level\n"
    "  levels [--json]                 list the levels and their transitions\n"
    "  report                          print the scan report (JSON)\n"
    "  token add --role viewer|operator [--tokens-file F]\n"
    "                                  create a token, store its hash in F (default: $LAMINA_TOKENS_FILE\n"
    "                                  or ./tokens), print the token once\n"
    "\n"
    "URL and token also come from LAMINA_URL and LAMINA_TOKEN (default URL http://127.0.0.1:8470).\n"
    "\n"
    "exit codes:\n"
    "  0  done\n"
    "  1  local failure (cannot read or write a file)\n"
    "  2  usage error\n"
    "  3  the server refused the request (4xx: bad request, not found, conflict, ...)\n"
    "  4  the server is unreachable (refused, timed out, connection lost)\n"
    "  5  the server failed (5xx) or answered something unintelligible\n"
    "  6  authentication or permission refused (401, 403)\n"
    "  7  watch: the scan ended in fault or was aborted\n";

enum Exit { k_ok = 0, k_local = 1, k_usage_error = 2, k_refused = 3, k_unreachable = 4, k_server_error = 5, k_auth = 6,
            k_scan_failed = 7 };

struct UsageError {
  std::string message;
};

struct Arguments {
  std::string url;
  std::string token;
  std::vector<std::string> words;            ///< the command words, in order
  std::map<std::string, std::string> given;  ///< the command's own options given ("--format" -> "stl"; "" for a flag)
};

int exit_for_status(int status) {
  if (status == 401 || status == 403) return k_auth;
  if (status >= 400 && status < 500) return k_refused;
  if (status >= 500 || status < 200) return k_server_error;
  return k_ok;
}

/// Prints the server's error body in one line and maps the status to an exit code.
int report_refusal(const HttpReply& reply) {
  std::string message = reply.body;
  const json body = json::parse(reply.body, nullptr, false);
  if (body.is_object() && body.contains("message")) {
    message = body.value("message", std::string{});
    if (body.contains("field")) message = body.value("field", std::string{}) + ": " + message;
  }
  std::fprintf(stderr, "laminactl: server answered %d: %s\n", reply.status, message.c_str());
  return exit_for_status(reply.status);
}

std::string format_z(std::optional<double> z) {
  if (!z) return "-";
  char text[32];
  std::snprintf(text, sizeof text, "%.3f mm", *z);
  return text;
}

/// Machine time as a technician reads it: "2 h 05 min", "3 min 07 s", "12.4 s".
std::string format_duration(double seconds) {
  if (!(seconds >= 0)) return "-";
  char text[48];
  const long whole = static_cast<long>(seconds + 0.5);
  if (seconds >= 3600) std::snprintf(text, sizeof text, "%ld h %02ld min", whole / 3600, (whole % 3600) / 60);
  else if (seconds >= 60) std::snprintf(text, sizeof text, "%ld min %02ld s", whole / 60, whole % 60);
  else std::snprintf(text, sizeof text, "%.1f s", seconds);
  return text;
}

std::string format_duration(std::optional<double> seconds) { return seconds ? format_duration(*seconds) : "-"; }

std::string bar(int done, int planned, int width = 24) {
  const int filled = planned > 0 ? std::min(width, done * width / planned) : 0;
  // Appended, not "[" + std::string&&: GCC 12 -O3 warns on that (-Wrestrict, GCC bug 105329).
  std::string text = "[";
  text.append(static_cast<std::size_t>(filled), '#');
  text.append(static_cast<std::size_t>(width - filled), '.');
  text += ']';
  return text;
}

class Client {
 public:
  explicit Client(ClientOptions options) : options_(std::move(options)) {}

  /// GET/POST returning the reply; ClientError propagates (mapped in main).
  HttpReply call(const std::string& method, const std::string& path, const std::string& body = {}) {
    return lamina::protocol::http_request(options_, method, path, body);
  }
  const ClientOptions& options() const { return options_; }

 private:
  ClientOptions options_;
};

std::optional<json> parse_json_reply(const HttpReply& reply) {
  json body = json::parse(reply.body, nullptr, false);
  if (body.is_discarded()) return std::nullopt;
  return body;
}

int print_status(Client& client, bool raw) {
  const HttpReply reply = client.call("GET", "/api/v1/status");
  if (reply.status != 200) return report_refusal(reply);
  const auto body = parse_json_reply(reply);
  if (!body || !body->is_object()) {
    std::fprintf(stderr, "laminactl: the status is not JSON\n");
    return k_server_error;
  }
  if (raw) {
    std::printf("%s\n", body->dump(2).c_str());
    return k_ok;
  }
  lamina::protocol::StatusSnapshot s;
  try {
    s = body->get<lamina::protocol::StatusSnapshot>();
  } catch (const json::exception& error) {
    std::fprintf(stderr, "laminactl: the status is not what this laminactl reads: %s\n", error.what());
    return k_server_error;
  }
  std::printf("state:          %s\n", lamina::protocol::to_string(s.state));
  std::printf("scan:           %s\n", s.scan_id.empty() ? "-" : s.scan_id.c_str());
  std::printf("levels:         %d / %d\n", s.levels_done, s.levels_planned);
  std::printf("hits:           %llu\n", static_cast<unsigned long long>(s.hits));
  std::printf("current level:  %s\n", format_z(s.current_level_z_mm).c_str());
  const auto& d = s.device;
  std::string device = d.kind.empty() ? "-" : d.kind;
  if (!d.driver.empty()) device += ", " + d.driver;
  if (!d.endpoint.empty()) device += " at " + d.endpoint;
  std::printf("device:         %s (%s)\n", device.c_str(), s.device_state.empty() ? "-" : s.device_state.c_str());
  if (s.device_position) {
    const auto& p = *s.device_position;
    std::printf("stylus:         X %.3f  Y %.3f  Z %.3f mm\n", p[0], p[1], p[2]);
  } else {
    std::printf("stylus:         -\n");
  }
  std::printf("machine time:   %s (remaining %s)\n", format_duration(s.machine_time_s).c_str(),
              format_duration(s.remaining_machine_time_s).c_str());
  std::printf("mesh revision:  %llu\n", static_cast<unsigned long long>(s.mesh_revision));
  if (s.plan) {
    const auto& p = *s.plan;
    const std::string levels = p.levels ? std::to_string(*p.levels) + " levels" : "";
    char spacing[32] = "";
    if (p.spacing) std::snprintf(spacing, sizeof spacing, "every %g mm", *p.spacing);
    std::printf("plan:           %s, z %g to %g mm, %s%s\n", p.strategy.c_str(), p.z_min, p.z_max, levels.c_str(), spacing);
  }
  if (!s.fault_reason.empty()) std::printf("fault:          %s\n", s.fault_reason.c_str());
  for (const auto& warning : s.warnings) std::printf("warning:        %s\n", warning.c_str());
  return k_ok;
}

int post_control(Client& client, const std::string& path, const std::string& what, const std::string& body = {}) {
  const HttpReply reply = client.call("POST", path, body);
  if (reply.status / 100 != 2) return report_refusal(reply);
  const auto answer = parse_json_reply(reply);
  if (answer && answer->contains("scan_id"))
    std::printf("%s: scan %s\n", what.c_str(), answer->value("scan_id", "").c_str());
  else
    std::printf("%s: accepted\n", what.c_str());
  return k_ok;
}

int fetch_mesh(Client& client, const std::string& format, const std::string& output) {
  const HttpReply reply = client.call("GET", "/api/v1/mesh?format=" + format);
  if (reply.status != 200) return report_refusal(reply);
  const std::filesystem::path target(output);
  const std::filesystem::path partial = target.string() + ".part";
  {
    std::ofstream out(partial, std::ios::binary | std::ios::trunc);
    out.write(reply.body.data(), static_cast<std::streamsize>(reply.body.size()));
    if (!out.flush()) {
      std::fprintf(stderr, "laminactl: cannot write %s\n", partial.c_str());
      return k_local;
    }
  }
  std::error_code ec;
  std::filesystem::rename(partial, target, ec);
  if (ec) {
    std::fprintf(stderr, "laminactl: cannot write %s: %s\n", output.c_str(), ec.message().c_str());
    return k_local;
  }
  std::printf("wrote %s (%zu bytes, %s, revision %s)\n", output.c_str(), reply.body.size(), format.c_str(),
              reply.header("x-lamina-revision").c_str());
  return k_ok;
}

int print_levels(Client& client, bool raw) {
  const HttpReply reply = client.call("GET", "/api/v1/levels");
  if (reply.status != 200) return report_refusal(reply);
  const auto levels = parse_json_reply(reply);
  if (!levels) {
    std::fprintf(stderr, "laminactl: the levels are not JSON\n");
    return k_server_error;
  }
  if (raw || !levels->is_array()) {
    std::printf("%s\n", levels->dump(2).c_str());
    return k_ok;
  }
  std::printf("%5s  %12s  %8s  %6s  %s\n", "level", "z", "contours", "hits", "transition to the level above");
  for (const json& entry : *levels) {
    lamina::protocol::LevelPayload level;
    try {
      level = entry.get<lamina::protocol::LevelPayload>();
    } catch (const json::exception& error) {
      std::fprintf(stderr, "laminactl: a level is not what this laminactl reads: %s\n", error.what());
      return k_server_error;
    }
    std::string transition = "-";
    if (level.transition_above) {
      transition.clear();
      for (const auto& kind : level.transition_above->kinds) transition += (transition.empty() ? "" : ", ") + kind;
      if (transition.empty()) transition = "(none)";
      if (level.transition_above->ambiguous) transition += " (ambiguous)";
    }
    std::printf("%5zu  %12s  %8zu  %6llu  %s\n", level.index, format_z(level.z).c_str(), level.contours.size(),
                static_cast<unsigned long long>(level.hits), transition.c_str());
  }
  return k_ok;
}

/// Follows the event stream; reconnects with ?since= when the connection drops.
class Watcher {
 public:
  explicit Watcher(Client& client) : client_(client), tty_(::isatty(STDOUT_FILENO) != 0) {}

  int run() {
    std::optional<lamina::protocol::EventStream> stream;
    int failures = 0;
    bool first = true;
    for (;;) {
      try {
        if (!stream) {
          stream.emplace(client_.options(), first ? std::nullopt : std::optional<std::uint64_t>(last_seq_));
          if (first) {
            // Subscribed first, then the snapshot: nothing can fall in between.
            if (const int code = refresh_status(); code != k_ok) return code;
            if (finished_) return finish_code_;
          }
          first = false;
          failures = 0;
        }
        const std::string text = stream->next();
        handle(text);
        if (finished_) {
          stream->close();
          return finish_code_;
        }
      } catch (const lamina::protocol::UpgradeRefused& refused) {
        std::fprintf(stderr, "\nlaminactl: %s\n", refused.what());
        return exit_for_status(refused.status());
      } catch (const ClientError& error) {
        stream.reset();
        if (++failures > 10) {
          std::fprintf(stderr, "\nlaminactl: %s; giving up\n", error.what());
          return k_unreachable;
        }
        line(std::string("connection lost (") + error.what() + "), reconnecting...");
        std::this_thread::sleep_for(std::chrono::milliseconds(300 * failures));
      }
    }
  }

 private:
  int refresh_status() {
    const HttpReply reply = client_.call("GET", "/api/v1/status");
    if (reply.status != 200) return report_refusal(reply);
    const auto body = parse_json_reply(reply);
    if (!body || !body->is_object()) return k_server_error;
    lamina::protocol::StatusSnapshot status;
    try {
      status = body->get<lamina::protocol::StatusSnapshot>();
    } catch (const json::exception& error) {
      std::fprintf(stderr, "\nlaminactl: the status is not what this laminactl reads: %s\n", error.what());
      return k_server_error;
    }
    levels_done_ = status.levels_done;
    levels_planned_ = status.levels_planned;
    hits_ = status.hits;
    machine_time_s_ = status.machine_time_s;
    remaining_s_ = status.remaining_machine_time_s;
    current_z_ = status.current_level_z_mm;
    set_state(lamina::protocol::to_string(status.state), status.fault_reason);
    return k_ok;
  }

  void set_state(const std::string& state, const std::string& reason) {
    if (state != state_) line("state: " + state + (reason.empty() ? "" : " (" + reason + ")"));
    state_ = state;
    if (state == "done") {
      finished_ = true;
      finish_code_ = k_ok;
      line("scan done: " + std::to_string(levels_done_) + " levels, " + std::to_string(hits_) + " hits, machine time " +
           format_duration(machine_time_s_));
    } else if (state == "fault" || state == "aborted") {
      finished_ = true;
      finish_code_ = k_scan_failed;
    }
  }

  void handle(const std::string& text) {
    namespace p = lamina::protocol;
    const json body = json::parse(text, nullptr, false);
    if (!body.is_object()) return;
    p::Event event;
    try {
      event = body.get<p::Event>();
    } catch (const json::exception&) {
      return;  // an event this laminactl does not know (a newer daemon's): nothing to show
    }
    if (event.seq != 0) last_seq_ = event.seq;
    if (const auto* e = std::get_if<p::StateEvent>(&event.payload)) {
      if (e->levels_planned > 0) levels_planned_ = e->levels_planned;
      set_state(p::to_string(e->state), e->reason);
    } else if (const auto* e = std::get_if<p::LevelStartedEvent>(&event.payload)) {
      levels_planned_ = e->levels_planned;
      current_z_ = e->z;
      draw_bar();
    } else if (const auto* e = std::get_if<p::LevelDoneEvent>(&event.payload)) {
      ++levels_done_;
      hits_ = e->scan_hits != 0 ? e->scan_hits : hits_ + e->hits;
      machine_time_s_ = e->machine_time_s;
      remaining_s_ = e->remaining_machine_time_s;
      char text_line[320];
      std::snprintf(text_line, sizeof text_line,
                    "level %3zu/%-3d z=%-12s %s %zu contour(s), %llu hits%s  machine %s, remaining %s",
                    e->level + 1, levels_planned_, format_z(e->z).c_str(), bar(levels_done_, levels_planned_).c_str(),
                    e->contours, static_cast<unsigned long long>(e->hits), e->refined ? " (refined)" : "",
                    format_duration(e->machine_time_s).c_str(), format_duration(e->remaining_machine_time_s).c_str());
      line(text_line);
    } else if (const auto* e = std::get_if<p::SlabEvent>(&event.payload)) {
      std::string kinds;
      for (const auto& kind : e->transition) kinds += (kinds.empty() ? "" : ", ") + kind;
      std::string text_line = "  slab " + std::to_string(e->lower) + "-" + std::to_string(e->upper) + ": " +
                              (kinds.empty() ? "(none)" : kinds);
      if (e->ambiguous) text_line += " (ambiguous)";
      line(text_line);
    } else if (const auto* e = std::get_if<p::RefineEvent>(&event.payload)) {
      line("  refine: a level inserted at z=" + format_z(e->z) + " between z=" + format_z(e->lower_z) + " and z=" +
           format_z(e->upper_z) + (e->reason.empty() ? "" : " (" + e->reason + ")"));
    } else if (const auto* e = std::get_if<p::MeshEvent>(&event.payload)) {
      mesh_revision_ = e->revision;
      draw_bar();
    } else if (const auto* e = std::get_if<p::WarningEvent>(&event.payload)) {
      line("warning: " + e->message);
    } else if (const auto* e = std::get_if<p::FaultEvent>(&event.payload)) {
      line("fault: " + e->reason);
    } else if (const auto* e = std::get_if<p::ResyncEvent>(&event.payload)) {
      line("(missed events while disconnected; resynchronised from the status)");
      refresh_status();
      last_seq_ = e->latest;
    }
  }

  /// Prints a line above the live bar (on a terminal) or just a line.
  void line(const std::string& text) {
    if (tty_) std::fputs("\r\x1b[2K", stdout);
    std::printf("%s\n", text.c_str());
    draw_bar();
  }

  void draw_bar() {
    if (!tty_) {
      std::fflush(stdout);
      return;
    }
    std::printf("\r\x1b[2K%s %d/%d levels  z=%s  %llu hits  machine %s, remaining %s  mesh r%llu",
                bar(levels_done_, levels_planned_).c_str(), levels_done_, levels_planned_, format_z(current_z_).c_str(),
                hits_, format_duration(machine_time_s_).c_str(), format_duration(remaining_s_).c_str(),
                static_cast<unsigned long long>(mesh_revision_));
    std::fflush(stdout);
  }

  Client& client_;
  bool tty_;
  std::uint64_t last_seq_ = 0;
  std::string state_;
  int levels_done_ = 0;
  int levels_planned_ = 0;
  unsigned long long hits_ = 0;
  double machine_time_s_ = 0;
  std::optional<double> remaining_s_;
  std::uint64_t mesh_revision_ = 0;
  std::optional<double> current_z_;
  bool finished_ = false;
  int finish_code_ = k_ok;
};

std::string env_or(const char* name, const std::string& fallback) {
  const char* value = std::getenv(name);
  return value && *value ? std::string(value) : fallback;
}

/// Takes the command's option `name` ("--format"); nullopt when not given.
std::optional<std::string> take_option(Arguments& arguments, const std::string& name) {
  const auto it = arguments.given.find(name);
  if (it == arguments.given.end()) return std::nullopt;
  std::string value = it->second;
  arguments.given.erase(it);
  return value;
}

bool take_flag(Arguments& arguments, const std::string& name) { return take_option(arguments, name).has_value(); }

/// Every word and option was the command's own.
void expect_no_more(const Arguments& arguments) {
  if (!arguments.words.empty()) throw UsageError{"unexpected argument '" + arguments.words.front() + "'"};
  if (!arguments.given.empty()) throw UsageError{arguments.given.begin()->first + " is no option of this command"};
}

int token_add(Arguments& arguments) {
  const auto role_text = take_option(arguments, "--role");
  const std::string file = take_option(arguments, "--tokens-file").value_or(env_or("LAMINA_TOKENS_FILE", "tokens"));
  expect_no_more(arguments);
  if (!role_text) throw UsageError{"token add needs --role viewer|operator"};
  const auto role = lamina::protocol::parse_role(*role_text);
  if (!role) throw UsageError{"--role must be viewer or operator, not '" + *role_text + "'"};
  try {
    const std::string token = lamina::protocol::generate_token();
    lamina::protocol::append_token(file, *role, token);
    std::printf("%s\n", token.c_str());
    std::fprintf(stderr, "added a %s token to %s; it is shown only this once\n", lamina::protocol::to_string(*role),
                 file.c_str());
  } catch (const std::exception& error) {
    std::fprintf(stderr, "laminactl: %s\n", error.what());
    return k_local;
  }
  return k_ok;
}

int run(Arguments arguments) {
  std::vector<std::string>& words = arguments.words;
  if (words.empty()) throw UsageError{"no command given"};
  const std::string command = words.front();
  words.erase(words.begin());
  if (command == "token") {
    if (words.empty() || words.front() != "add") throw UsageError{"token: the only subcommand is 'add'"};
    words.erase(words.begin());
    return token_add(arguments);
  }

  ClientOptions options;
  try {
    options.endpoint = lamina::protocol::parse_url(arguments.url);
  } catch (const std::invalid_argument& error) {
    throw UsageError{std::string("--url: ") + error.what()};
  }
  options.token = arguments.token;
  Client client(options);

  if (command == "status") {
    const bool raw = take_flag(arguments, "--json");
    expect_no_more(arguments);
    return print_status(client, raw);
  }
  if (command == "scan") {
    if (words.empty()) throw UsageError{"scan needs start, pause, resume or abort"};
    const std::string action = words.front();
    words.erase(words.begin());
    if (action == "start") {
      const auto config = take_option(arguments, "--config");
      expect_no_more(arguments);
      std::string plan;
      if (config) {
        std::ifstream in(*config, std::ios::binary);
        if (!in) {
          std::fprintf(stderr, "laminactl: cannot read %s\n", config->c_str());
          return k_local;
        }
        std::ostringstream text;
        text << in.rdbuf();
        plan = text.str();
        if (json::parse(plan, nullptr, false).is_discarded()) {
          std::fprintf(stderr, "laminactl: %s is not JSON (the plan: fields of the [scan] table)\n", config->c_str());
          return k_local;
        }
      }
      return post_control(client, "/api/v1/scan", "scan start", plan);
    }
    if (action == "pause" || action == "resume" || action == "abort") {
      expect_no_more(arguments);
      return post_control(client, "/api/v1/scan/" + action, action);
    }
    throw UsageError{"unknown scan action '" + action + "'"};
  }
  if (command == "pause" || command == "resume" || command == "abort") {
    expect_no_more(arguments);
    return post_control(client, "/api/v1/scan/" + command, command);
  }
  if (command == "machine") {
    if (words.empty() || (words.front() != "home" && words.front() != "stop"))
      throw UsageError{"machine needs home or stop"};
    const std::string action = words.front();
    words.erase(words.begin());
    expect_no_more(arguments);
    return post_control(client, "/api/v1/machine/" + action, "machine " + action);
  }
  if (command == "mesh") {
    const std::string format = take_option(arguments, "--format").value_or("ply");
    const auto output = take_option(arguments, "-o");
    expect_no_more(arguments);
    if (format != "ply" && format != "stl" && format != "obj" && format != "off")
      throw UsageError{"--format must be ply, stl, obj or off"};
    if (!output) throw UsageError{"mesh needs -o FILE"};
    return fetch_mesh(client, format, *output);
  }
  if (command == "levels") {
    const bool raw = take_flag(arguments, "--json");
    expect_no_more(arguments);
    return print_levels(client, raw);
  }
  if (command == "report") {
    expect_no_more(arguments);
    const HttpReply reply = client.call("GET", "/api/v1/report");
    if (reply.status != 200) return report_refusal(reply);
    const auto report = parse_json_reply(reply);
    std::printf("%s\n", report ? report->dump(2).c_str() : reply.body.c_str());
    return k_ok;
  }
  if (command == "watch") {
    expect_no_more(arguments);
    return Watcher(client).run();
  }
  throw UsageError{"unknown command '" + command + "'"};
}

}  // namespace

int main(int argc, char** argv) {
  namespace po = boost::program_options;
  Arguments arguments;
  arguments.url = env_or("LAMINA_URL", "http://127.0.0.1:8470");
  arguments.token = env_or("LAMINA_TOKEN", "");
  // One option table for laminactl and its commands; each command then
  // takes the options that are its own and refuses the others.
  po::options_description table;
  table.add_options()                                          //
      ("help,h", "")                                          //
      ("version", "")                                         //
      ("url", po::value<std::string>())                       //
      ("token", po::value<std::string>())                     //
      ("json", "")                                            //
      ("config", po::value<std::string>())                    //
      ("format", po::value<std::string>())                    //
      ("output,o", po::value<std::string>())                  //
      ("role", po::value<std::string>())                      //
      ("tokens-file", po::value<std::string>())               //
      ("words", po::value<std::vector<std::string>>());
  po::positional_options_description words;
  words.add("words", -1);
  try {
    po::variables_map values;
    try {
      const int style = po::command_line_style::default_style & ~po::command_line_style::allow_guessing;
      po::store(po::command_line_parser(argc, argv).options(table).positional(words).style(style).run(), values);
      po::notify(values);
    } catch (const po::error& error) {
      throw UsageError{error.what()};
    }
    if (values.count("help")) {
      std::fputs(k_usage, stdout);
      return k_ok;
    }
    if (values.count("version")) {
      std::printf("laminactl %s\n", lamina::k_version);
      return k_ok;
    }
    if (values.count("url")) arguments.url = values["url"].as<std::string>();
    if (values.count("token")) arguments.token = values["token"].as<std::string>();
    if (values.count("words")) arguments.words = values["words"].as<std::vector<std::string>>();
    for (const char* name : {"json", "config", "format", "output", "role", "tokens-file"}) {
      if (!values.count(name)) continue;
      const std::string option = std::string(name) == "output" ? "-o" : "--" + std::string(name);
      arguments.given[option] = values[name].value().type() == typeid(std::string) ? values[name].as<std::string>() : "";
    }
    return run(std::move(arguments));
  } catch (const UsageError& error) {
    std::fprintf(stderr, "laminactl: %s (try --help)\n", error.message.c_str());
    return k_usage_error;
  } catch (const ClientError& error) {
    std::fprintf(stderr, "laminactl: %s\n", error.what());
    return error.kind() == ClientError::Kind::unreachable ? k_unreachable : k_server_error;
  } catch (const std::exception& error) {
    std::fprintf(stderr, "laminactl: %s\n", error.what());
    return k_server_error;
  }
}
