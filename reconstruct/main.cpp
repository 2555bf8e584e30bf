// lamina-reconstruct IN.contours OUT.(ply|off|obj|stl) [--report R.json]
// Offline reconstruction of a contour file (DESIGN.md sections 4.1, 4.2).

#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

#include "lamina/version.hpp"

namespace {

constexpr const char* k_usage =
    "usage: lamina-reconstruct IN.contours OUT.(ply|off|obj|stl) [--report R.json]\n"
    "\n"
    "Reconstructs a closed surface from the planar contours in IN (format: DESIGN.md 4.2)\n"
    "and writes it to OUT; the extension picks the format.\n"
    "\n"
    "  --report R.json  write per-slab transitions, topology, area, volume and timings\n"
    "  --help           show this text\n"
    "  --version        show the version\n";

struct Options {
  std::string input, output, report;
};

}  // namespace

int main(int argc, char** argv) {
  Options options;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(k_usage, stdout);
      return 0;
    }
    if (arg == "--version") {
      std::printf("lamina-reconstruct %s\n", lamina::k_version);
      return 0;
    }
    if (arg == "--report") {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "lamina-reconstruct: --report needs a file name\n");
        return 2;
      }
      options.report = argv[++i];
    } else if (arg.starts_with("--")) {
      std::fprintf(stderr, "lamina-reconstruct: unknown option '%s' (try --help)\n", argv[i]);
      return 2;
    } else {
      positional.emplace_back(arg);
    }
  }
  if (positional.size() != 2) {
    std::fprintf(stderr, "lamina-reconstruct: expected IN.contours and OUT.(ply|off|obj|stl) (try --help)\n");
    return 2;
  }
  options.input = positional[0];
  options.output = positional[1];
  std::fprintf(stderr, "lamina-reconstruct: reconstruction is not implemented yet\n");
  return 3;
}
