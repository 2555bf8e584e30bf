// laminactl: the technician's command-line client of laminad (DESIGN.md section 4.1).

#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "lamina/version.hpp"

namespace {

constexpr const char* k_usage =
    "usage: laminactl [--url URL] [--token T] COMMAND\n"
    "\n"
    "commands:\n"
    "  status                          scan state, levels, hits, device\n"
    "  scan start [--config FILE]      start a scan (operator)\n"
    "  pause | resume | abort          control the running scan (operator)\n"
    "  mesh [--format ply|stl|obj|off] -o FILE   fetch the current skin\n"
    "  watch                           follow the scan, a progress bar per level\n"
    "  levels                          list the levels and their transitions\n"
    "  token add --role viewer|operator   create a token, print it once\n"
    "\n"
    "URL and token also come from LAMINA_URL and LAMINA_TOKEN (default URL http://127.0.0.1:8470).\n";

}  // namespace

int main(int argc, char** argv) {
  std::string command;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(k_usage, stdout);
      return 0;
    }
    if (arg == "--version") {
      std::printf("laminactl %s\n", lamina::k_version);
      return 0;
    }
    if ((arg == "--url" || arg == "--token") && i + 1 < argc) {
      ++i;
      continue;
    }
    if (command.empty() && !arg.starts_with("-")) command = arg;
  }
  if (command.empty()) {
    std::fprintf(stderr, "laminactl: no command given (try --help)\n");
    return 2;
  }
  std::fprintf(stderr, "laminactl: '%s' is not implemented yet\n", command.c_str());
  return 3;
}
