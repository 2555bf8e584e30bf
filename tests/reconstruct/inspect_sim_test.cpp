// The inspection of hits the simulated machine reports (sim/machine.hpp):
// ball centres of a 1 mm stylus with the simulator's probe noise, touched in
// horizontal probe moves on CGAL's elephant and on a generated lump, each
// placed on the table as [sim] place puts it, against the nominal placed as
// [inspect] place puts it. The deviation is the probe noise plus what the
// stylus compensation gets wrong (nothing, on the nominal itself): issue 21,
// "a simulated part against its own nominal".
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

#include "reconstruct/inspect.hpp"
#include "sim/machine.hpp"
#include "sim/part.hpp"
#include "tests/reconstruct/inspection_parts.hpp"

namespace lamina::reconstruct {
namespace {

constexpr double k_noise = 0.002;   // mm, one sigma per axis: [sim] noise's default
constexpr double k_stylus = 1.0;    // mm, [probe] stylus_radius's default

sim::TriangleMesh to_sim(const TriangleMesh& m) {
  sim::TriangleMesh out;
  for (const auto& v : m.vertices) out.vertices.push_back({v.x, v.y, v.z});
  out.triangles = m.triangles;
  return out;
}

/// Levels every `spacing_mm`, each probed from `directions` azimuths toward
/// the part's axis: the touches' ball centres, with the stylus radius.
InspectionInput probe_levels(sim::Machine& machine, const sim::Box3& box, double spacing_mm, int directions,
                             std::size_t* misses) {
  const double cx = 0.5 * (box.min.x + box.max.x), cy = 0.5 * (box.min.y + box.max.y);
  const double reach = 0.5 * std::hypot(box.max.x - box.min.x, box.max.y - box.min.y) + 2 * k_stylus + 3;
  InspectionInput input;
  for (double z = box.min.z + spacing_mm; z < box.max.z - 0.5 * spacing_mm; z += spacing_mm) {
    InspectionLevel level{z, {}};
    for (int k = 0; k < directions; ++k) {
      const double a = 2 * std::numbers::pi * (k + 0.37) / directions;
      machine.set_position({cx + reach * std::cos(a), cy + reach * std::sin(a), z});
      const auto motion = machine.probe({cx, cy, z}, 300);
      if (!motion.ok()) ADD_FAILURE() << "probe refused at z " << z << ": " << motion.error().message;
      if (!motion.ok() || !motion->touched) {
        ++*misses;
        continue;
      }
      const auto& c = motion->touch_position;
      level.points.push_back({{c.x, c.y, c.z}, k_stylus});
    }
    if (!level.points.empty()) input.levels.push_back(std::move(level));
  }
  return input;
}

struct SimCase {
  const char* name;
  TriangleMesh (*make)();
  Point3 place;
};

TriangleMesh elephant() { return test::load_cgal_part("elephant", 70, 1); }
TriangleMesh blob() { return test::make_blob(31, 60, 5); }

const SimCase k_cases[] = {{"elephant", elephant, {150, 150, 0}}, {"blob", blob, {83.5, 191.25, 12}}};

class InspectSimulated : public ::testing::TestWithParam<SimCase> {};

TEST_P(InspectSimulated, AgainstItsOwnNominalTheDeviationIsTheProbeNoise) {
  const SimCase& c = GetParam();
  const TriangleMesh drawn = c.make();
  sim::PartOptions part_options;
  part_options.place = sim::Vec3{c.place.x, c.place.y, c.place.z};
  const auto part = sim::Part::from_mesh(to_sim(drawn), part_options, c.name);
  sim::MachineOptions machine_options;
  machine_options.stylus_radius_mm = k_stylus;
  machine_options.noise_sigma_mm = k_noise;
  machine_options.require_homing = false;
  machine_options.seed = 21;
  sim::Machine machine(part, machine_options);
  std::size_t misses = 0;
  const InspectionInput input = probe_levels(machine, part->bounding_box(), 2.0, 120, &misses);

  // The nominal as drawn, placed the way [inspect] place says.
  const Nominal nominal(place_mesh(drawn, c.place), c.name);
  for (Alignment alignment : {Alignment::none, Alignment::best_fit}) {
    SCOPED_TRACE(std::string(c.name) + " " + std::string(to_string(alignment)));
    InspectOptions options;
    options.alignment = alignment;
    options.start = FitStart::placement;
    options.tolerance = {-3 * k_noise, 3 * k_noise};
    const Inspection result = inspect(nominal, input, options);
    const DeviationStats& s = result.overall;
    ASSERT_GT(s.count, 1000u);
    // Three sigma of the noise, plus the compensation's error: a ball centre
    // lies one radius out along the surface's normal, exactly, so none.
    EXPECT_NEAR(s.sigma, k_noise, 0.15 * k_noise);
    EXPECT_LT(std::abs(s.mean), 4 * k_noise / std::sqrt(static_cast<double>(s.count)) + 2e-5);
    EXPECT_GE(s.within_tolerance, 0.99);
    EXPECT_LT(std::max(-s.min, s.max), 6 * k_noise);
    // The surface points are on the part (the deviation off the nominal),
    // not a radius out: exactly on a smooth stretch of the nominal; near its
    // edges and folds (the elephant's facets) the step along the
    // pseudo-normal lands up to a few micrometres off that, less than the
    // noise itself.
    std::size_t exact = 0;
    double worst = 0;
    for (const auto& level : result.levels)
      for (const auto& p : level.points) {
        const double off = std::abs(nominal.closest(result.transform.apply(p.surface)).signed_distance - p.deviation);
        exact += off < 1e-6;
        worst = std::max(worst, off);
      }
    EXPECT_GT(static_cast<double>(exact) / static_cast<double>(s.count), 0.8);
    EXPECT_LT(worst, 1.5 * k_noise);
    if (alignment == Alignment::best_fit) {
      EXPECT_LT(result.transform.displacement_bound(nominal.bounds().min, nominal.bounds().max), 0.002);
    }
    std::printf("[ figures  ] %s %s: %zu hits (%zu misses), mean %.5f sigma %.5f min %.5f max %.5f mm, "
                "within 3 sigma %.4f\n",
                c.name, std::string(to_string(alignment)).c_str(), s.count, misses, s.mean, s.sigma, s.min, s.max,
                s.within_tolerance);
  }
}

TEST_P(InspectSimulated, AMisplacedNominalShowsAsTheOffsetWithoutAlignment) {
  // [inspect] place 0.3 mm off where the part stands: with `none` every
  // deviation carries the offset along its normal; best-fit takes it out.
  const SimCase& c = GetParam();
  const TriangleMesh drawn = c.make();
  sim::PartOptions part_options;
  part_options.place = sim::Vec3{c.place.x, c.place.y, c.place.z};
  const auto part = sim::Part::from_mesh(to_sim(drawn), part_options, c.name);
  sim::MachineOptions machine_options;
  machine_options.noise_sigma_mm = k_noise;
  machine_options.require_homing = false;
  sim::Machine machine(part, machine_options);
  std::size_t misses = 0;
  const InspectionInput input = probe_levels(machine, part->bounding_box(), 2.0, 60, &misses);
  const Point3 off{c.place.x + 0.3, c.place.y, c.place.z};
  const Nominal nominal(place_mesh(drawn, off), c.name);
  InspectOptions none;
  const Inspection fixed = inspect(nominal, input, none);
  // Points whose normal faces +x are inside the moved nominal by 0.3 n_x.
  // To first order: the slope of the deviations on the normals' x is the
  // offset, and little is left beside it (the second-order term where the
  // surface curves tightly, the facets' turn).
  double dn = 0, nn = 0;
  std::vector<std::pair<double, double>> pairs;
  for (const auto& level : fixed.levels)
    for (const auto& p : level.points) {
      const ClosestPoint q = nominal.closest(p.surface);
      dn += p.deviation * q.normal.x;
      nn += q.normal.x * q.normal.x;
      pairs.emplace_back(p.deviation, q.normal.x);
    }
  const double slope = dn / nn;
  std::vector<double> residual;
  for (const auto& [d, nx] : pairs) residual.push_back(std::abs(d - slope * nx));
  std::nth_element(residual.begin(), residual.begin() + static_cast<std::ptrdiff_t>(residual.size() / 2), residual.end());
  const double median = residual[residual.size() / 2];
  EXPECT_NEAR(slope, -0.3, 0.015);
  // The median: on the elephant's trunk and tail (about 1 mm thick at this
  // size) 0.3 mm is no first-order offset.
  EXPECT_LT(median, 0.01);
  std::printf("[ figures  ] %s placed 0.3 mm off: slope on n_x %.4f mm, median residual %.4f mm\n", c.name, slope, median);
  EXPECT_GT(fixed.overall.rms, 0.1);
  InspectOptions fit;
  fit.alignment = Alignment::best_fit;
  fit.start = FitStart::placement;
  const Inspection fitted = inspect(nominal, input, fit);
  const Point3 centre{0.5 * (nominal.bounds().min.x + nominal.bounds().max.x) - 0.3,
                      0.5 * (nominal.bounds().min.y + nominal.bounds().max.y),
                      0.5 * (nominal.bounds().min.z + nominal.bounds().max.z)};
  const Point3 moved = fitted.transform.apply(centre);
  EXPECT_LT(test::norm3(test::operator-(moved, Point3{centre.x + 0.3, centre.y, centre.z})), 0.02);
  EXPECT_LT(fitted.transform.rotation_angle() * 180 / std::numbers::pi, 0.01);
  EXPECT_LT(fitted.overall.rms, 3 * k_noise);
}

INSTANTIATE_TEST_SUITE_P(Parts, InspectSimulated, ::testing::ValuesIn(k_cases),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace lamina::reconstruct
