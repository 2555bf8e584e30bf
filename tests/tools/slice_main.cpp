// lamina-slice: a mesh's exact sections at generic levels, as a contour file
// (DESIGN.md 4.2): the input of lamina-reconstruct that a perfect probe
// would give. tests/tools/vtk_compare.py feeds the same file to VTK.
//
//   lamina-slice MESH LEVELS OUT.contours [--size MM]
//
// MESH (OFF/PLY/STL/OBJ) is scaled about the origin so that its largest
// bounding-box extent is MM (default 100, as the development meshes are in
// the tests), then cut at LEVELS generic heights (reconstruct/slice.hpp).
// Exit status: 0 written; 2 bad command line or input, one line on stderr.

#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <string_view>
#include <vector>

#include "reconstruct/contour_file.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/slice.hpp"

namespace {

namespace rc = lamina::reconstruct;

constexpr const char* k_usage =
    "usage: lamina-slice MESH LEVELS OUT.contours [--size MM]\n"
    "\n"
    "Scales MESH so that its largest extent is MM (default 100), cuts it at LEVELS\n"
    "generic levels and writes the closed sections as a contour file.\n";

int fail(const std::string& message) {
  std::fprintf(stderr, "lamina-slice: %s\n", message.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> positional;
  double size = 100;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(k_usage, stdout);
      return 0;
    }
    if (arg == "--size") {
      if (i + 1 >= argc) return fail("--size needs a value in mm");
      try {
        size = std::stod(argv[++i]);
      } catch (const std::exception&) {
        return fail("--size: not a number: " + std::string(argv[i]));
      }
      if (!(size > 0)) return fail("--size must be positive");
    } else if (arg.starts_with("--")) {
      return fail("unknown option '" + std::string(arg) + "' (try --help)");
    } else {
      positional.emplace_back(arg);
    }
  }
  if (positional.size() != 3) return fail("expected MESH LEVELS OUT.contours (try --help)");
  try {
    const unsigned long levels = std::stoul(positional[1]);
    if (levels < 2) return fail("LEVELS must be at least 2");
    rc::TriangleMesh mesh = rc::read_mesh_file(positional[0]);
    rc::Point3 lo = mesh.vertices.front(), hi = lo;
    for (const auto& v : mesh.vertices) {
      lo = {std::min(lo.x, v.x), std::min(lo.y, v.y), std::min(lo.z, v.z)};
      hi = {std::max(hi.x, v.x), std::max(hi.y, v.y), std::max(hi.z, v.z)};
    }
    const double scale = size / std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
    for (auto& v : mesh.vertices) v = {v.x * scale, v.y * scale, v.z * scale};
    const rc::Slices slices = rc::slice_mesh(mesh, rc::generic_levels(mesh, levels));
    rc::write_contour_file(slices.contours, positional[2]);
    std::size_t points = 0;
    for (const auto& level : slices.contours.levels)
      for (const auto& contour : level.contours) points += contour.points.size();
    std::printf("%s: %zu levels, %zu points, %zu open sections left out\n", positional[2].c_str(),
                slices.contours.levels.size(), points, slices.open_polylines);
    return 0;
  } catch (const std::exception& e) {
    return fail(e.what());
  }
}
