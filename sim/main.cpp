// lamina-sim: emulates a CMM or arm probing a part (DESIGN.md section 4.1).

#include <cstdio>
#include <string>
#include <string_view>

#include "lamina/version.hpp"
#include "sim/part_spec.hpp"

namespace {

constexpr const char* k_usage =
    "usage: lamina-sim --object MESH [--scale S] [--place X,Y,Z]\n"
    "                  --protocol grbl|modbus-tcp|modbus-rtu|arm (--pty LINK | --listen HOST:PORT)\n"
    "                  [--stylus-radius R] [--noise SIGMA] [--seed N] [--fault SPEC]\n"
    "                  [--time-scale K] [--trace-levels FROM:TO:STEP]\n"
    "\n"
    "Emulates a machine probing the part MESH (an OFF/PLY/STL/OBJ file, or a primitive:\n"
    "sphere:R, box:X,Y,Z, cylinder:R,H, torus:R,r, double-torus:R,r; mm).\n"
    "\n"
    "  --help      show this text\n"
    "  --version   show the version\n";

}  // namespace

int main(int argc, char** argv) {
  std::string object;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(k_usage, stdout);
      return 0;
    }
    if (arg == "--version") {
      std::printf("lamina-sim %s\n", lamina::k_version);
      return 0;
    }
    if (arg == "--object" && i + 1 < argc) object = argv[++i];
  }
  if (object.empty()) {
    std::fprintf(stderr, "lamina-sim: --object is required (try --help)\n");
    return 2;
  }
  try {
    (void)lamina::sim::parse_part_spec(object);
  } catch (const lamina::sim::PartSpecError& e) {
    std::fprintf(stderr, "lamina-sim: %s\n", e.what());
    return 2;
  }
  std::fprintf(stderr, "lamina-sim: the machine emulators are not implemented yet\n");
  return 3;
}
