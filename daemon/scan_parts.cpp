#include "daemon/scan_parts.hpp"

#include <cmath>
#include <utility>

#include "daemon/level_assembly.hpp"
#include "daemon/stylus_compensation.hpp"
#include "reconstruct/polygon_util.hpp"

namespace lamina::daemon {

namespace {

/// Adapts one of the planner's strategies to the session's LevelWalker.
template <class Strategy>
class PlannerWalker final : public LevelWalker {
public:
  explicit PlannerWalker(Strategy strategy) : strategy_(std::move(strategy)) {}
  std::optional<Step> next() override { return strategy_.next(); }
  bool report(const StepReport& outcome) override { return strategy_.report(outcome); }
  nlohmann::json search_report() const override {
    if constexpr (requires { strategy_.search_report(); }) return strategy_.search_report();
    else return nullptr;
  }

private:
  Strategy strategy_;
};

}  // namespace

LevelPrediction level_prediction(const std::vector<journal::Hit>& hits, double z, const Config& config) {
  LevelPrediction prediction;
  prediction.z = z;
  const PlaneFrame frame = make_plane_frame(config.scan.normal).value_or(PlaneFrame{});
  if (!hits.empty()) prediction.last_hit = frame.to_plane(hits.back().position);
  if (hits.size() < 3) return prediction;
  std::vector<LevelHit> level_hits;
  level_hits.reserve(hits.size());
  for (const auto& h : hits) level_hits.push_back({h.position, h.direction});
  const auto level = assemble_level(level_hits, z, frame, assembly_options(config));
  for (std::size_t i = 0; i < level.contours.size(); ++i) {
    const auto& contour = level.contours[i].points;
    if (contour.size() < 3) continue;
    int depth = 0;  // contours around it: odd, a hole
    for (std::size_t j = 0; j < level.contours.size(); ++j)
      if (j != i && level.contours[j].points.size() >= 3 &&
          reconstruct::point_in_polygon(contour.front(), level.contours[j].points))
        ++depth;
    prediction.contours.push_back({contour, depth % 2 == 1});
  }
  return prediction;
}

SearchMap make_search_map(const Config& config) {
  const double r = config.probe.stylus_radius;
  // A hole min_feature wide lets the ball centre down a disc min_feature - 2r
  // across: a square lattice of that over root 2 puts a point in it.
  const double cell = std::max(r, (config.scan.min_feature - 2 * r) / std::sqrt(2.0));
  return SearchMap(cell);
}

AssemblyOptions assembly_options(const Config& config) {
  return {config.scan.point_spacing, config.scan.gap_factor, config.scan.outlier_distance, 3, true};
}

WalkerFactory make_walker_factory(const Config& config) {
  const PlaneFrame frame = make_plane_frame(config.scan.normal).value_or(PlaneFrame{});
  const WalkOptions options = WalkOptions::from(config, frame);
  return [config, options](const WalkContext& context) -> std::unique_ptr<LevelWalker> {
    if (config.scan.strategy == ScanStrategy::radial)
      return std::make_unique<PlannerWalker<RadialSweep>>(RadialSweep(context.z, options, context.at));
    return std::make_unique<PlannerWalker<LevelWalk>>(LevelWalk(options, context));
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
