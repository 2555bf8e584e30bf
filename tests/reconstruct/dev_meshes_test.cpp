// The proof on real meshes (issue 3), CI subset: CGAL's development meshes
// (scaled to 100 mm), sliced exactly at generic levels, reconstructed:
//   - always closed, manifold, outward and free of self-intersections;
//   - at 120 levels, genus and components those of the original (not femur:
//     its scanned surface has tunnels and bumps finer than the spacing);
//   - symmetric Hausdorff distance to the original at most one level spacing.
// The full 30/60/120 table, with timings: tests/bench/dev_meshes_bench.cpp.
//
// Requirements not met yet are listed in k_open_gaps with the figure
// measured. A case whose only failures are listed gaps is reported as
// SKIPPED by CTest (never as passed), and a listed gap that passes fails the
// case, so that the list cannot go stale.
//
// The Hausdorff distance is measured to 10% of the spacing here (the
// benchmark's table: 2%); under the sanitizers the finer bound costs minutes.

#include <cstdio>
#include <ostream>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

#include "tests/reconstruct/dev_meshes.hpp"

namespace lamina::reconstruct::proof {
namespace {

struct Case {
  DevMesh mesh;
  std::size_t levels;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.mesh.name << " at " << c.levels << " levels"; }

struct OpenGap {
  std::string_view mesh;
  std::size_t levels;
  std::string_view check;  ///< "surface", "topology" or "hausdorff"
  std::string_view measured;
};

// Measured on the recon-core skin of commit f546244 (bench_dev_meshes, test output).
constexpr OpenGap k_open_gaps[] = {
    // Out of reach at 30 levels (RotorSmallAt30LevelsHasAFeatureNoContourSees):
    // the floor of the slot in the rotor's end (x 17..45 mm), 2.1 mm thick
    // (z -44.35..-42.2, and its mirror at the top), lies inside slab 1
    // (-45..-41.66) and slab 27, about 2 h in plan from both levels'
    // material: no surface over the levels' material comes within 1.93 h of
    // its vertices (2.00 h of its surface). The genus there is right since
    // the branch step separates extra overlaps (it was 3: handles in slabs 7
    // and 21).
    {"rotor_small", 30, "hausdorff", "H = 2.0 h, unseen by the contours 1.9 h"},
};

const OpenGap* open_gap(const Case& c, std::string_view check) {
  for (const auto& gap : k_open_gaps)
    if (gap.mesh == c.mesh.name && gap.levels == c.levels && gap.check == check) return &gap;
  return nullptr;
}

constexpr double k_precision = 0.1;  ///< of the level spacing, for the Hausdorff distance

/// Runs `ok` as the check named `check`: a plain expectation, unless it is an
/// open gap (then a failure is collected as known, and a pass fails as stale).
void require(const Case& c, std::string_view check, bool ok, const std::string& figures, std::string& known) {
  if (const OpenGap* gap = open_gap(c, check)) {
    EXPECT_FALSE(ok) << "open gap closed: remove {" << c.mesh.name << ", " << c.levels << ", " << check
                     << "} from k_open_gaps; now " << figures;
    if (!ok) known += std::string(known.empty() ? "" : "; ") + std::string(check) + " (was: " + std::string(gap->measured) + ")";
    return;
  }
  EXPECT_TRUE(ok) << c.mesh.name << "/" << c.levels << " " << check << ": " << figures;
}

class DevMeshProof : public ::testing::TestWithParam<Case> {};

TEST_P(DevMeshProof, ReconstructionIsClosedManifoldAndCloseToTheOriginal) {
  const Case c = GetParam();
  const TriangleMesh original = load_dev_mesh(c.mesh.name);
  const Figures f = prove(original, c.levels, k_precision);
  ASSERT_EQ(f.open_sections, 0u) << "the slicer found open sections: the original is not closed";
  ASSERT_TRUE(f.reconstructed) << f.error;
  const MeshCheck& m = f.check;
  char figures[400];
  std::snprintf(figures, sizeof figures,
                "closed %d manifold %d outward %d self-intersections %zu unreferenced vertices %zu genus %ld (true %ld) components %zu, "
                "H %.3f mm = %.2f h (to 0.1 h; h %.3f mm; unseen by the contours %.2f h), %zu triangles, %.0f ms",
                m.closed, m.manifold, m.outward, m.self_intersections, m.unreferenced_vertices, m.genus, c.mesh.genus, m.components,
                f.hausdorff_mm, f.hausdorff_mm / f.spacing_mm, f.spacing_mm, f.unseen_mm / f.spacing_mm, m.triangles,
                f.reconstruct_ms);
  std::printf("%s/%zu: %s\n", c.mesh.name, c.levels, figures);

  std::string known;
  require(c, "surface", m.closed && m.manifold && m.outward && m.self_intersections == 0 && m.unreferenced_vertices == 0,
          figures, known);
  if (c.levels >= 120 && std::string_view(c.mesh.name) != "femur")
    require(c, "topology", m.genus == c.mesh.genus && m.components == c.mesh.components, figures, known);
  require(c, "hausdorff", f.hausdorff_mm >= 0 && f.hausdorff_mm <= f.spacing_mm, figures, known);
  if (!known.empty() && !HasFailure()) GTEST_SKIP() << "known gap, not met: " << known << "; now " << figures;
}

// The open Hausdorff gap of rotor_small at 30 levels is not the skin's: the
// original has points 2 spacings in plan from the material of both levels of
// their slab (the slot's floor plate, thinner than a spacing, between two
// levels), so no surface over the levels' material comes within one spacing.
TEST(DevMeshProof, RotorSmallAt30LevelsHasAFeatureNoContourSees) {
  const TriangleMesh original = load_dev_mesh("rotor_small");
  for (const std::size_t levels : {30u, 60u}) {
    const Slices slices = slice_mesh(original, generic_levels(original, levels));
    const double spacing = k_part_size_mm / static_cast<double>(levels);  // its largest extent is its height
    const double unseen = unseen_feature_mm(original, slices);
    std::printf("rotor_small/%zu: unseen by the contours %.3f mm = %.2f h\n", levels, unseen, unseen / spacing);
    if (levels == 30) EXPECT_GT(unseen, 1.5 * spacing) << "the slot's floor lies between two levels";
    else EXPECT_LT(unseen, spacing) << "at 60 levels a level cuts the slot's floor";
  }
}

// CI subset, sized for ASan on 2 cores: every mesh at 30 levels; 120 levels
// for all but knot1 (60 here) and couplingdown (30 only): at 120 they have
// 75k and 91k triangles and take 5 and 21 s of CPU in a release build. They
// are in the benchmark's full table at 120 (both right: genus 1 and 9).
INSTANTIATE_TEST_SUITE_P(
    Cgal, DevMeshProof,
    ::testing::Values(Case{k_dev_meshes[0], 30}, Case{k_dev_meshes[0], 120}, Case{k_dev_meshes[1], 30},
                      Case{k_dev_meshes[1], 120}, Case{k_dev_meshes[2], 30}, Case{k_dev_meshes[2], 120},
                      Case{k_dev_meshes[3], 30}, Case{k_dev_meshes[3], 60}, Case{k_dev_meshes[4], 30},
                      Case{k_dev_meshes[4], 120}, Case{k_dev_meshes[5], 30}, Case{k_dev_meshes[5], 60},
                      Case{k_dev_meshes[5], 120}, Case{k_dev_meshes[6], 30}),
    [](const auto& info) { return std::string(info.param.mesh.name) + "_" + std::to_string(info.param.levels); });

}  // namespace
}  // namespace lamina::reconstruct::proof
