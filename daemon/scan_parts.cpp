#include "daemon/scan_parts.hpp"

#include <utility>

#include "daemon/level_assembly.hpp"
#include "daemon/stylus_compensation.hpp"

namespace lamina::daemon {

namespace {

/// Adapts one of the planner's strategies to the session's LevelWalker.
template <class Strategy>
class PlannerWalker final : public LevelWalker {
public:
  explicit PlannerWalker(Strategy strategy) : strategy_(std::move(strategy)) {}
  std::optional<ProbeMove> next() override { return strategy_.next(); }
  std::vector<drivers::Vec3> leave() override {
    if constexpr (requires { strategy_.leave_path(); }) return strategy_.leave_path();
    else return {};
  }
  bool report(const ProbeReport& outcome) override { return strategy_.report(outcome); }

private:
  Strategy strategy_;
};

/// The hits of the level below as seed contours (plane coordinates, ball
/// centres), for contours the border of the region cannot reach.
std::vector<std::vector<Point2>> seeds_from(const std::vector<drivers::Vec3>& below, const PlaneFrame& frame,
                                            const Config& config) {
  if (below.size() < 3) return {};
  std::vector<LevelHit> hits;
  for (const auto& p : below) hits.push_back({p, {0, 0, 0}});
  const auto level = assemble_level(hits, frame.level_of(below.front()), frame, assembly_options(config));
  // Only holes (contours inside an odd number of others) need seeds: the
  // border of the region reaches every outer wall.
  auto inside = [](const Point2& p, const std::vector<Point2>& polygon) {
    bool in = false;
    for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
      const auto& a = polygon[i];
      const auto& b = polygon[j];
      if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
    }
    return in;
  };
  std::vector<std::vector<Point2>> seeds;
  for (std::size_t i = 0; i < level.contours.size(); ++i) {
    const auto& contour = level.contours[i].points;
    if (contour.empty()) continue;
    int depth = 0;
    for (std::size_t j = 0; j < level.contours.size(); ++j)
      if (j != i && level.contours[j].points.size() >= 3 && inside(contour.front(), level.contours[j].points)) ++depth;
    if (depth % 2 == 1) seeds.push_back(contour);
  }
  return seeds;
}

}  // namespace

AssemblyOptions assembly_options(const Config& config) {
  return {config.scan.point_spacing, config.scan.gap_factor, config.scan.outlier_distance, 3, true};
}

WalkerFactory make_walker_factory(const Config& config) {
  const PlaneFrame frame = make_plane_frame(config.scan.normal).value_or(PlaneFrame{});
  const WalkOptions options = WalkOptions::from(config, frame);
  return [config, frame, options](double z, const std::vector<drivers::Vec3>& below) -> std::unique_ptr<LevelWalker> {
    if (config.scan.strategy == ScanStrategy::radial)
      return std::make_unique<PlannerWalker<RadialSweep>>(RadialSweep(z, options));
    return std::make_unique<PlannerWalker<ContourFollower>>(ContourFollower(z, options, seeds_from(below, frame, config)));
  };
}

LevelAssembler make_level_assembler(const Config& config) {
  const PlaneFrame frame = make_plane_frame(config.scan.normal).value_or(PlaneFrame{});
  const AssemblyOptions options = assembly_options(config);
  const double radius = config.probe.stylus_radius;
  return [frame, options, radius](double z, const std::vector<journal::Hit>& hits,
                                  std::string& error) -> std::optional<reconstruct::RawLevel> {
    std::vector<LevelHit> level_hits;
    level_hits.reserve(hits.size());
    for (const auto& h : hits) level_hits.push_back({h.position, h.direction});
    const auto level = assemble_level(level_hits, z, frame, options);
    if (level.contours.empty()) {
      error = std::to_string(hits.size()) + " hits made no contour: the part was not found on this level";
      return std::nullopt;
    }
    auto raw = compensate_stylus(level, radius);
    if (raw.contours.empty()) {
      error = "every contour collapsed under the stylus compensation (radius " + std::to_string(radius) + " mm)";
      return std::nullopt;
    }
    return raw;
  };
}

}  // namespace lamina::daemon
