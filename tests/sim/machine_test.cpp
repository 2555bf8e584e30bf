// The simulated machine: homing, moves, probing a sphere from every direction,
// soft limits, machine time, seeded noise and touch faults.

#include "sim/machine.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "drivers/errors.hpp"
#include "sim/part.hpp"
#include "sim/primitives.hpp"

namespace lamina::sim {
namespace {

using drivers::DeviceError;

Vec3 add(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 sub(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 mul(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
double norm(Vec3 a) { return std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

constexpr double k_radius = 25;            // sphere:25
const Vec3 k_centre{150, 150, 50 + k_radius};  // placed with its bottom at (150, 150, 50)

std::shared_ptr<const Part> sphere_part() {
  static const auto part = Part::load("sphere:25", PartOptions{1.0, Vec3{150, 150, 50}, false, nullptr});
  return part;
}

/// The same sphere tessellated to 0.05 mm: for the tests that do not measure
/// against the analytic shape (it loads much faster under sanitizers).
std::shared_ptr<const Part> coarse_sphere_part() {
  static const auto part = Part::from_mesh(make_sphere(k_radius, 0.05), PartOptions{1.0, Vec3{150, 150, 50}, false, nullptr});
  return part;
}

/// Unit directions spread over the whole sphere (Fibonacci lattice).
std::vector<Vec3> directions(int n) {
  std::vector<Vec3> out;
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n;
    const double rho = std::sqrt(1 - z * z);
    out.push_back({rho * std::cos(golden * i), rho * std::sin(golden * i), z});
  }
  return out;
}

MachineOptions options() {
  MachineOptions o;
  o.stylus_radius_mm = 1.0;
  o.envelope = {{0, 0, 0}, {300, 300, 200}};
  return o;
}

Motion must(drivers::Result<Motion> r) {
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  return r.ok() ? r.value() : Motion{};
}

TEST(Machine, HomesThenMovesAndRefusesBeforeHoming) {
  Machine machine(coarse_sphere_part(), options());
  EXPECT_FALSE(machine.homed());
  auto early = machine.move({10, 10, 150}, 1000);
  ASSERT_FALSE(early.ok());
  EXPECT_EQ(early.error().code, DeviceError::not_homed);
  must(machine.home());
  EXPECT_TRUE(machine.homed());
  EXPECT_EQ(machine.position(), (Vec3{0, 0, 200}));
  const Motion m = must(machine.move({10, 20, 150}, 1000));
  EXPECT_EQ(machine.position(), (Vec3{10, 20, 150}));
  EXPECT_EQ(m.end, (Vec3{10, 20, 150}));
}

TEST(Machine, TouchesTheSphereWithinOneMicronFromEveryDirection) {
  Machine machine(sphere_part(), options());
  must(machine.home());
  const double r = machine.options().stylus_radius_mm;
  int count = 0;
  double worst_mesh = 0, worst_analytic = 0;
  for (const Vec3& d : directions(500)) {
    // Start 10 mm off the surface, probe through the centre (normal approach).
    const Vec3 start = add(k_centre, mul(k_radius + r + 10, d));
    if (!drivers::Envelope{{0, 0, 0}, {300, 300, 200}}.contains(start)) continue;
    machine.set_position(start);  // (a straight move from the last start could cross the part)
    const Motion hit = must(machine.probe(k_centre, 300));
    ASSERT_TRUE(hit.touched);
    // The ball centre sits at r from the mesh (the simulator's truth) ...
    worst_mesh = std::max(worst_mesh, std::abs(sphere_part()->distance(hit.touch_position) - r));
    // ... and reads as the analytic sphere within its tessellation tolerance.
    worst_analytic = std::max(worst_analytic, std::abs(norm(sub(hit.touch_position, k_centre)) - (k_radius + r)));
    // On the commanded line.
    const Vec3 off = sub(hit.touch_position, k_centre);
    EXPECT_NEAR(norm(sub(off, mul(norm(off), d))), 0, 1e-9);
    must(machine.move(start, 3000));
    ++count;
  }
  EXPECT_GT(count, 300);
  EXPECT_LT(worst_mesh, 1e-6);
  EXPECT_LT(worst_analytic, k_primitive_tolerance_mm + 1e-6);
}

TEST(Machine, TouchesAimedAtVerticesAndEdgesOfTheTessellation) {
  // Along the ray from the centre through a mesh vertex (which lies on the
  // true sphere) the ball meets that vertex first: centre at exactly R + r.
  // Through an edge's midpoint it meets the edge: at |midpoint - centre| + r.
  Machine machine(sphere_part(), options());
  must(machine.home());
  const double r = 1.0;
  const auto& mesh = sphere_part()->mesh();
  for (std::size_t i = 0; i < mesh.triangles.size(); i += 97) {
    const auto& t = mesh.triangles[i];
    const Vec3 vertex = mesh.vertices[t[0]];
    const Vec3 middle = mul(0.5, add(mesh.vertices[t[1]], mesh.vertices[t[2]]));
    for (const Vec3& aim : {vertex, middle}) {
      const Vec3 d = mul(1 / norm(sub(aim, k_centre)), sub(aim, k_centre));
      const Vec3 start = add(k_centre, mul(k_radius + r + 5, d));
      if (!drivers::Envelope{{0, 0, 0}, {300, 300, 200}}.contains(start)) continue;
      machine.set_position(start);
      const Motion hit = must(machine.probe(k_centre, 300));
      ASSERT_TRUE(hit.touched);
      EXPECT_NEAR(norm(sub(hit.touch_position, k_centre)), norm(sub(aim, k_centre)) + r, 1e-6);
      EXPECT_NEAR(sphere_part()->distance(hit.touch_position), r, 1e-6);
    }
  }
}

TEST(Machine, GrazingTouchesSitOnTheMesh) {
  // Lines that pass the centre at an offset just under R + r: the ball grazes
  // the sphere, contact lands on vertices and edges of the tessellation.
  Machine machine(sphere_part(), options());
  must(machine.home());
  const double r = 1.0;
  int touched = 0, missed = 0;
  for (const Vec3& d : directions(200)) {
    // A direction perpendicular to d.
    const Vec3 helper = std::abs(d.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0};
    Vec3 side{d.y * helper.z - d.z * helper.y, d.z * helper.x - d.x * helper.z, d.x * helper.y - d.y * helper.x};
    side = mul(1 / norm(side), side);
    for (double offset : {k_radius + r - 0.05, k_radius + r - 0.004, k_radius + r + 0.004}) {
      const Vec3 start = add(add(k_centre, mul(offset, side)), mul(40, d));
      const Vec3 end = add(add(k_centre, mul(offset, side)), mul(-40, d));
      if (!drivers::Envelope{{0, 0, 0}, {300, 300, 200}}.contains(start) ||
          !drivers::Envelope{{0, 0, 0}, {300, 300, 200}}.contains(end))
        continue;
      machine.set_position(start);
      const Motion hit = must(machine.probe(end, 300));
      if (hit.touched) {
        ++touched;
        EXPECT_NEAR(sphere_part()->distance(hit.touch_position), r, 1e-6);
        EXPECT_NEAR(norm(sub(hit.touch_position, k_centre)), k_radius + r, k_primitive_tolerance_mm + 1e-6);
      } else {
        ++missed;
        EXPECT_EQ(hit.end, end);
        EXPECT_GT(sphere_part()->distance(add(k_centre, mul(offset, side))), r);
      }
    }
  }
  EXPECT_GT(touched, 100);
  EXPECT_GT(missed, 10);
}

TEST(Machine, MissReportsTheTarget) {
  Machine machine(coarse_sphere_part(), options());
  must(machine.home());
  must(machine.move({20, 20, 100}, 3000));
  const Motion miss = must(machine.probe({20, 20, 10}, 300));
  EXPECT_FALSE(miss.touched);
  EXPECT_EQ(machine.position(), (Vec3{20, 20, 10}));
}

TEST(Machine, ProbeStartingInContactOrInsideIsAnError) {
  Machine machine(coarse_sphere_part(), options());
  must(machine.home());
  machine.set_position(k_centre);  // inside the material
  auto inside = machine.probe({150, 150, 190}, 300);
  ASSERT_FALSE(inside.ok());
  EXPECT_EQ(inside.error().code, DeviceError::probe_in_contact);
  machine.set_position({150, 150, 50 + 2 * k_radius + 0.5});  // ball overlaps the top
  auto contact = machine.probe({150, 150, 190}, 300);
  ASSERT_FALSE(contact.ok());
  EXPECT_EQ(contact.error().code, DeviceError::probe_in_contact);
  // Resting on the surface after a touch: probing deeper is refused, backing off works.
  machine.set_position({150, 150, 180});
  const Motion hit = must(machine.probe({150, 150, 60}, 300));
  ASSERT_TRUE(hit.touched);
  auto again = machine.probe({150, 150, 60}, 300);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, DeviceError::probe_in_contact);
  auto deeper = machine.move({150, 150, 60}, 3000);  // a plain move deeper is refused too
  ASSERT_FALSE(deeper.ok());
  EXPECT_EQ(deeper.error().code, DeviceError::probe_in_contact);
  must(machine.move({150, 150, 120}, 3000));  // retract part-way along the probe's path
  must(machine.move({150, 150, 180}, 3000));
}

TEST(Machine, MovesIntoThePartAreRefused) {
  Machine machine(coarse_sphere_part(), options());
  must(machine.home());
  must(machine.move({150, 150, 180}, 3000));
  auto crash = machine.move({150, 150, 60}, 3000);
  ASSERT_FALSE(crash.ok());
  EXPECT_EQ(crash.error().code, DeviceError::probe_in_contact);
  EXPECT_EQ(machine.position(), (Vec3{150, 150, 180}));
}

TEST(Machine, SoftLimitsRefuseTargetsOutsideTheEnvelope) {
  Machine machine(coarse_sphere_part(), options());
  must(machine.home());
  for (const Vec3& target : {Vec3{-0.001, 10, 10}, Vec3{10, 300.5, 10}, Vec3{10, 10, 201}}) {
    auto move = machine.move(target, 1000);
    ASSERT_FALSE(move.ok());
    EXPECT_EQ(move.error().code, DeviceError::outside_envelope);
    auto probe = machine.probe(target, 1000);
    ASSERT_FALSE(probe.ok());
    EXPECT_EQ(probe.error().code, DeviceError::outside_envelope);
  }
  EXPECT_EQ(machine.position(), (Vec3{0, 0, 200}));
}

TEST(Machine, TimeFollowsFeedAndAcceleration) {
  MachineOptions o = options();
  o.acceleration_mm_per_s2 = 100;
  o.max_feed_mm_per_min = 6000;
  Machine machine(nullptr, o);
  must(machine.home());
  const double t0 = machine.machine_time_s();
  // Long move: 100 mm at 600 mm/min = 10 mm/s; ramps take 0.1 s each over 0.5 mm.
  must(machine.move({100, 0, 200}, 600));
  const Motion long_move = must(machine.move({100, 100, 200}, 600));
  EXPECT_NEAR(long_move.duration_s, 100.0 / 10 + 10.0 / 100, 1e-12);
  // Short move: never reaches the feed, triangular profile 2 sqrt(L / a).
  const Motion short_move = must(machine.move({100, 100.2, 200}, 6000));
  EXPECT_NEAR(short_move.duration_s, 2 * std::sqrt(0.2 / 100), 1e-12);
  // Feeds above the maximum are clamped.
  const Motion clamped = must(machine.move({100, 0, 200}, 60000));
  EXPECT_NEAR(clamped.duration_s, 100.2 / 100 + 100.0 / 100, 1e-12);
  EXPECT_GT(machine.machine_time_s() - t0, long_move.duration_s + short_move.duration_s + clamped.duration_s);
  // The profile plays back: half time is half way (symmetric), ends at the end.
  EXPECT_NEAR(long_move.at(long_move.duration_s / 2).y, 50, 1e-9);
  EXPECT_NEAR(long_move.at(0.05).y, 0.5 * 100 * 0.05 * 0.05, 1e-12);
  EXPECT_EQ(long_move.at(long_move.duration_s), long_move.end);
}

TEST(Machine, ProbeTimeEndsAtTheTouch) {
  MachineOptions o = options();
  o.acceleration_mm_per_s2 = 1000;
  Machine machine(coarse_sphere_part(), o);
  must(machine.home());
  must(machine.move({150, 150, 150}, 3000));
  const Motion hit = must(machine.probe({150, 150, 80}, 600));
  ASSERT_TRUE(hit.touched);
  const double travelled = 150 - hit.end.z;  // about 150 - 101
  EXPECT_NEAR(hit.duration_s, 0.01 + (travelled - 0.05) / 10, 1e-9);
  EXPECT_EQ(hit.at(hit.duration_s), hit.end);
}

TEST(Machine, InterruptStopsPartWay) {
  Machine machine(nullptr, options());
  must(machine.home());
  const double before = machine.machine_time_s();
  const Motion m = must(machine.move({0, 0, 100}, 600));
  machine.interrupt(m, m.duration_s / 2);
  EXPECT_NEAR(machine.position().z, 150, 1e-9);
  EXPECT_NEAR(machine.machine_time_s() - before, m.duration_s / 2, 1e-12);
}

std::vector<Vec3> run_noisy(std::uint64_t seed) {
  MachineOptions o = options();
  o.noise_sigma_mm = 0.002;
  o.seed = seed;
  Machine machine(sphere_part(), o);
  EXPECT_TRUE(machine.home().ok());
  std::vector<Vec3> hits;
  for (const Vec3& d : directions(40)) {
    if (d.z < -0.2) continue;
    const Vec3 start = add(k_centre, mul(k_radius + 6, d));
    machine.set_position(start);
    auto hit = machine.probe(k_centre, 300);
    EXPECT_TRUE(hit.ok() && hit->touched);
    if (hit.ok()) hits.push_back(hit->touch_position);
    EXPECT_TRUE(machine.move(start, 3000).ok());
  }
  return hits;
}

TEST(Machine, SameSeedSameHitsAndNoiseHasTheRequestedSpread) {
  const auto a = run_noisy(42), b = run_noisy(42), c = run_noisy(43);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 20u);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // Radial residuals have roughly sigma 2 um (a loose check of the scale).
  double sum2 = 0;
  for (const Vec3& p : a) {
    const double e = norm(sub(p, k_centre)) - (k_radius + 1);
    sum2 += e * e;
  }
  const double rms = std::sqrt(sum2 / a.size());
  EXPECT_GT(rms, 0.0008);
  EXPECT_LT(rms, 0.005);
}

TEST(Machine, PreTravelShiftsTheReportAlongTheProbeDirection) {
  MachineOptions o = options();
  o.pre_travel_mm = 0.01;
  Machine machine(sphere_part(), o);
  must(machine.home());
  must(machine.move({150, 150, 150}, 3000));
  const Motion hit = must(machine.probe({150, 150, 80}, 300));
  ASSERT_TRUE(hit.touched);
  EXPECT_NEAR(hit.touch_position.z, hit.contact_position.z - 0.01, 1e-12);
  EXPECT_NEAR(hit.contact_position.z, 50 + 2 * k_radius + 1, k_primitive_tolerance_mm);
}

TEST(Machine, MissedAndFalseTouchFaultsAreObservable) {
  MachineOptions o = options();
  o.missed_touch_probability = 1.0;
  Machine missing(coarse_sphere_part(), o);
  must(missing.home());
  must(missing.move({150, 150, 150}, 3000));
  const Motion missed = must(missing.probe({150, 150, 80}, 300));
  EXPECT_FALSE(missed.touched);
  EXPECT_TRUE(missed.missed_touch);
  EXPECT_EQ(missing.position(), (Vec3{150, 150, 80}));  // ran on, into the part
  EXPECT_FALSE(missing.probe({150, 150, 190}, 300).ok());  // now inside: probing is refused
  must(missing.move({150, 150, 150}, 3000));               // but it can be driven out

  o = options();
  o.false_touch_probability = 1.0;
  Machine jumpy(coarse_sphere_part(), o);
  must(jumpy.home());
  must(jumpy.move({20, 20, 150}, 3000));
  const Motion ghost = must(jumpy.probe({20, 20, 10}, 300));  // nothing there
  EXPECT_TRUE(ghost.touched);
  EXPECT_TRUE(ghost.false_touch);
  EXPECT_GT(ghost.touch_position.z, 10);
  EXPECT_LT(ghost.touch_position.z, 150);

  // Half the touches missed over many probes with a seed: some of each, reproducible.
  auto count_missed = [](std::uint64_t seed) {
    MachineOptions p = options();
    p.missed_touch_probability = 0.5;
    p.seed = seed;
    Machine machine(coarse_sphere_part(), p);
    EXPECT_TRUE(machine.home().ok());
    int n = 0;
    for (int i = 0; i < 40; ++i) {
      machine.set_position({150, 150, 150});
      auto hit = machine.probe({150, 150, 80}, 300);
      EXPECT_TRUE(hit.ok());
      if (hit.ok() && hit->missed_touch) ++n;
    }
    return n;
  };
  const int n = count_missed(5);
  EXPECT_GT(n, 5);
  EXPECT_LT(n, 35);
  EXPECT_EQ(n, count_missed(5));
}

TEST(Machine, ShaftCheckRefusesReachingUnderAnOverhang) {
  // A torus lying flat on z = 20 (tube between radii 20 and 40 around
  // (150, 150), z in [20, 40]): under the tube a vertical shaft cannot reach.
  const auto torus = Part::from_mesh(make_torus(30, 10, 0.02), PartOptions{1.0, Vec3{150, 150, 20}, false, nullptr});
  for (bool check : {false, true}) {
    MachineOptions o = options();
    o.check_shaft = check;
    Machine machine(torus, o);
    must(machine.home());
    must(machine.move({100, 150, 100}, 3000));
    must(machine.move({100, 150, 10}, 3000));  // beside the torus: the shaft is clear
    auto under = machine.move({180, 150, 10}, 3000);
    if (!check) {
      EXPECT_TRUE(under.ok());  // the ball alone passes under the tube
      continue;
    }
    ASSERT_FALSE(under.ok());
    EXPECT_EQ(under.error().code, DeviceError::rejected);
    EXPECT_EQ(machine.position(), (Vec3{100, 150, 10}));
    // A probe from above through the hole is fine.
    must(machine.move({100, 150, 100}, 3000));
    must(machine.move({150, 150, 100}, 3000));
    const Motion down = must(machine.probe({150, 150, 10}, 300));
    EXPECT_FALSE(down.touched);
  }
}

}  // namespace
}  // namespace lamina::sim
