// laminactl: the technician's command-line client of laminad (DESIGN.md section 4.1).

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "lamina/version.hpp"
#include "protocol/client.hpp"
#include "protocol/role.hpp"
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
  std::vector<std::string> words;  ///< command words and their own flags, in order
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

std::string format_z(const json& value) {
  if (!value.is_number()) return "-";
  char text[32];
  std::snprintf(text, sizeof text, "%.3f mm", value.get<double>());
  return text;
}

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
  const auto status = parse_json_reply(reply);
  if (!status || !status->is_object()) {
    std::fprintf(stderr, "laminactl: the status is not JSON\n");
    return k_server_error;
  }
  if (raw) {
    std::printf("%s\n", status->dump(2).c_str());
    return k_ok;
  }
  const json& s = *status;
  std::printf("state:          %s\n", s.value("state", "?").c_str());
  std::printf("scan:           %s\n", s.value("scan_id", "").empty() ? "-" : s.value("scan_id", "").c_str());
  std::printf("levels:         %d / %d\n", s.value("levels_done", 0), s.value("levels_planned", 0));
  std::printf("hits:           %llu\n", static_cast<unsigned long long>(s.value("hits", 0ULL)));
  std::printf("current level:  %s\n", format_z(s.value("current_level_z", json())).c_str());
  std::printf("device:         %s\n", s.value("device_state", "").c_str());
  std::printf("mesh revision:  %llu\n", static_cast<unsigned long long>(s.value("mesh_revision", 0ULL)));
  if (s.contains("fault_reason")) std::printf("fault:          %s\n", s.value("fault_reason", "").c_str());
  for (const auto& warning : s.value("warnings", json::array()))
    std::printf("warning:        %s\n", warning.is_string() ? warning.get<std::string>().c_str() : warning.dump().c_str());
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
  std::printf("%5s  %12s  %8s  %s\n", "level", "z", "contours", "transition to the level above");
  std::size_t index = 0;
  for (const json& level : *levels) {
    const json contours = level.value("contours", json());
    const std::size_t count = contours.is_array() ? contours.size() : contours.is_number() ? contours.get<std::size_t>() : 0;
    const json transition = level.value("transition", json());
    std::printf("%5zu  %12s  %8zu  %s\n", level.value("index", index), format_z(level.value("z", json())).c_str(), count,
                transition.is_string() ? transition.get<std::string>().c_str() : transition.is_null() ? "-" : transition.dump().c_str());
    ++index;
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
    const auto status = parse_json_reply(reply);
    if (!status || !status->is_object()) return k_server_error;
    levels_done_ = status->value("levels_done", 0);
    levels_planned_ = status->value("levels_planned", 0);
    hits_ = status->value("hits", 0ULL);
    set_state(status->value("state", "idle"), status->value("fault_reason", ""));
    return k_ok;
  }

  void set_state(const std::string& state, const std::string& reason) {
    if (state != state_) line("state: " + state + (reason.empty() ? "" : " (" + reason + ")"));
    state_ = state;
    if (state == "done") {
      finished_ = true;
      finish_code_ = k_ok;
      line("scan done: " + std::to_string(levels_done_) + " levels");
    } else if (state == "fault" || state == "aborted") {
      finished_ = true;
      finish_code_ = k_scan_failed;
    }
  }

  void handle(const std::string& text) {
    const json event = json::parse(text, nullptr, false);
    if (!event.is_object()) return;
    if (event.contains("seq") && event["seq"].is_number_unsigned()) last_seq_ = event["seq"].get<std::uint64_t>();
    const std::string type = event.value("type", "");
    if (type == "state") {
      levels_planned_ = event.value("levels_planned", levels_planned_);
      set_state(event.value("state", state_), event.value("reason", ""));
    } else if (type == "level_started") {
      levels_planned_ = event.value("levels_planned", levels_planned_);
      current_z_ = event.value("z", json());
      draw_bar();
    } else if (type == "level_done") {
      ++levels_done_;
      levels_done_ = std::max(levels_done_, event.value("level", -1) + 1);
      hits_ += event.value("hits", 0ULL);
      char text_line[256];
      std::snprintf(text_line, sizeof text_line, "level %3d/%-3d z=%-12s %s %d contour(s), %llu hits",
                    event.value("level", levels_done_ - 1), levels_planned_, format_z(event.value("z", json())).c_str(),
                    bar(levels_done_, levels_planned_).c_str(), event.value("contours", 0),
                    static_cast<unsigned long long>(event.value("hits", 0ULL)));
      line(text_line);
    } else if (type == "slab") {
      std::string text_line = "  slab " + std::to_string(event.value("lower", -1)) + "-" +
                              std::to_string(event.value("upper", -1)) + ": " + event.value("transition", "?");
      if (event.value("ambiguous", false)) text_line += " (ambiguous)";
      line(text_line);
    } else if (type == "refine") {
      line("  refine: a level inserted at z=" + format_z(event.value("z", json())) + " between levels " +
           std::to_string(event.value("lower", -1)) + " and " + std::to_string(event.value("upper", -1)));
    } else if (type == "mesh") {
      mesh_revision_ = event.value("revision", mesh_revision_);
      draw_bar();
    } else if (type == "warning") {
      line("warning: " + event.value("message", text));
    } else if (type == "fault") {
      line("fault: " + event.value("reason", text));
    } else if (type == "resync") {
      line("(missed events while disconnected; resynchronised from the status)");
      refresh_status();
      if (event.contains("latest") && event["latest"].is_number_unsigned()) last_seq_ = event["latest"].get<std::uint64_t>();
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
    std::printf("\r\x1b[2K%s %d/%d levels  z=%s  mesh r%llu", bar(levels_done_, levels_planned_).c_str(), levels_done_,
                levels_planned_, format_z(current_z_).c_str(), static_cast<unsigned long long>(mesh_revision_));
    std::fflush(stdout);
  }

  Client& client_;
  bool tty_;
  std::uint64_t last_seq_ = 0;
  std::string state_;
  int levels_done_ = 0;
  int levels_planned_ = 0;
  unsigned long long hits_ = 0;
  std::uint64_t mesh_revision_ = 0;
  json current_z_;
  bool finished_ = false;
  int finish_code_ = k_ok;
};

std::string env_or(const char* name, const std::string& fallback) {
  const char* value = std::getenv(name);
  return value && *value ? std::string(value) : fallback;
}

/// Takes "--name VALUE" out of `words`; nullopt when absent.
std::optional<std::string> take_option(std::vector<std::string>& words, const std::string& name) {
  for (std::size_t i = 0; i < words.size(); ++i) {
    if (words[i] == name) {
      if (i + 1 >= words.size()) throw UsageError{name + " needs a value"};
      std::string value = words[i + 1];
      words.erase(words.begin() + static_cast<long>(i), words.begin() + static_cast<long>(i) + 2);
      return value;
    }
    if (words[i].starts_with(name + "=")) {
      std::string value = words[i].substr(name.size() + 1);
      words.erase(words.begin() + static_cast<long>(i));
      return value;
    }
  }
  return std::nullopt;
}

bool take_flag(std::vector<std::string>& words, const std::string& name) {
  for (std::size_t i = 0; i < words.size(); ++i)
    if (words[i] == name) {
      words.erase(words.begin() + static_cast<long>(i));
      return true;
    }
  return false;
}

void expect_no_more(const std::vector<std::string>& words) {
  if (!words.empty()) throw UsageError{"unexpected argument '" + words.front() + "'"};
}

int token_add(std::vector<std::string>& words) {
  const auto role_text = take_option(words, "--role");
  const std::string file = take_option(words, "--tokens-file").value_or(env_or("LAMINA_TOKENS_FILE", "tokens"));
  expect_no_more(words);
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
    return token_add(words);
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
    const bool raw = take_flag(words, "--json");
    expect_no_more(words);
    return print_status(client, raw);
  }
  if (command == "scan") {
    if (words.empty()) throw UsageError{"scan needs start, pause, resume or abort"};
    const std::string action = words.front();
    words.erase(words.begin());
    if (action == "start") {
      const auto config = take_option(words, "--config");
      expect_no_more(words);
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
      expect_no_more(words);
      return post_control(client, "/api/v1/scan/" + action, action);
    }
    throw UsageError{"unknown scan action '" + action + "'"};
  }
  if (command == "pause" || command == "resume" || command == "abort") {
    expect_no_more(words);
    return post_control(client, "/api/v1/scan/" + command, command);
  }
  if (command == "machine") {
    if (words.empty() || (words.front() != "home" && words.front() != "stop"))
      throw UsageError{"machine needs home or stop"};
    const std::string action = words.front();
    words.erase(words.begin());
    expect_no_more(words);
    return post_control(client, "/api/v1/machine/" + action, "machine " + action);
  }
  if (command == "mesh") {
    const std::string format = take_option(words, "--format").value_or("ply");
    const auto output = take_option(words, "-o");
    expect_no_more(words);
    if (format != "ply" && format != "stl" && format != "obj" && format != "off")
      throw UsageError{"--format must be ply, stl, obj or off"};
    if (!output) throw UsageError{"mesh needs -o FILE"};
    return fetch_mesh(client, format, *output);
  }
  if (command == "levels") {
    const bool raw = take_flag(words, "--json");
    expect_no_more(words);
    return print_levels(client, raw);
  }
  if (command == "report") {
    expect_no_more(words);
    const HttpReply reply = client.call("GET", "/api/v1/report");
    if (reply.status != 200) return report_refusal(reply);
    const auto report = parse_json_reply(reply);
    std::printf("%s\n", report ? report->dump(2).c_str() : reply.body.c_str());
    return k_ok;
  }
  if (command == "watch") {
    expect_no_more(words);
    return Watcher(client).run();
  }
  throw UsageError{"unknown command '" + command + "'"};
}

}  // namespace

int main(int argc, char** argv) {
  Arguments arguments;
  arguments.url = env_or("LAMINA_URL", "http://127.0.0.1:8470");
  arguments.token = env_or("LAMINA_TOKEN", "");
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      if (arg == "--help" || arg == "-h") {
        std::fputs(k_usage, stdout);
        return k_ok;
      }
      if (arg == "--version") {
        std::printf("laminactl %s\n", lamina::k_version);
        return k_ok;
      }
      if (arg == "--url" || arg == "--token") {
        if (i + 1 >= argc) throw UsageError{arg + " needs a value"};
        (arg == "--url" ? arguments.url : arguments.token) = argv[++i];
        continue;
      }
      if (arg.starts_with("--url=")) {
        arguments.url = arg.substr(6);
        continue;
      }
      if (arg.starts_with("--token=")) {
        arguments.token = arg.substr(8);
        continue;
      }
      if (arguments.words.empty() && arg.starts_with("-")) throw UsageError{"unknown option '" + arg + "'"};
      arguments.words.push_back(arg);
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
