#include "reconstruct/inspector.hpp"

#include <algorithm>
#include <utility>

namespace lamina::reconstruct {

Inspector::Inspector(std::shared_ptr<const Nominal> nominal, InspectorOptions options)
    : nominal_(std::move(nominal)), options_(std::move(options)), transform_(options_.placement) {
  if (!nominal_) throw InspectionError("inspection: no nominal");
  check_tolerance(options_.tolerance);
  if (!(options_.coverage_radius_mm > 0)) throw InspectionError("inspection: the coverage radius must be positive");
  fit_.transform = transform_;
}

DeviationStats Inspector::add_level(double z, std::vector<ProbePoint> points) {
  RigidTransform transform;
  bool first = false;
  {
    std::lock_guard lock(mutex_);
    transform = transform_;
    first = levels_.empty();
  }
  if (first && !points.empty()) {
    InspectionInput input;
    input.levels.push_back({z, points});
    check_overlap(*nominal_, input, options_.placement);
  }
  // The level's own deviations, under the alignment as it stands.
  std::vector<ClosestPoint> closest;
  auto level_deviations =
      std::make_shared<const std::vector<PointDeviation>>(deviations(*nominal_, points, transform, &closest));
  std::vector<double> values;
  values.reserve(points.size());
  for (const auto& d : *level_deviations) values.push_back(d.deviation);
  const DeviationStats stats = deviation_stats(values, options_.tolerance);

  // One Gauss-Newton step over this level and the sample of earlier ones:
  // the closest points just found are the step's first correspondences.
  // (sample_ and its hints are the writer's alone: no lock.)
  std::optional<FitResult> step;
  if (options_.alignment == Alignment::best_fit && !points.empty()) {
    std::vector<ProbePoint> fit_points = points;
    fit_points.insert(fit_points.end(), sample_.begin(), sample_.end());
    std::vector<ClosestPoint> hints = closest;
    hints.insert(hints.end(), sample_hints_.begin(), sample_hints_.end());
    FitOptions once = options_.fit;
    once.max_iterations = 1;
    once.max_points = 0;
    once.final_evaluation = false;
    once.exact_hints = points.size();  // the level's closest points were just found under this transform
    step = fit_to_nominal(*nominal_, fit_points, transform, once, &hints);
    std::copy(hints.begin() + static_cast<std::ptrdiff_t>(points.size()), hints.end(), sample_hints_.begin());
  }
  // The new points join the sample (reservoir sampling: every point seen so
  // far is in it with the same chance), each with its closest point as hint.
  for (std::size_t i = 0; i < points.size(); ++i) {
    ++seen_;
    if (sample_.size() < options_.fit_sample) {
      sample_.push_back(points[i]);
      sample_hints_.push_back(closest[i]);
    } else {
      const std::size_t slot = std::uniform_int_distribution<std::size_t>(0, seen_ - 1)(random_);
      if (slot < sample_.size()) sample_[slot] = points[i], sample_hints_[slot] = closest[i];
    }
  }

  std::lock_guard lock(mutex_);
  levels_[z] = Level{std::make_shared<const std::vector<ProbePoint>>(std::move(points)), std::move(level_deviations),
                     transform, stats};
  if (step) {
    steps_ += step->iterations;
    transform_ = step->transform;
    fit_ = *step;
    fit_.iterations = steps_;
  }
  settled_ = false;
  ++revision_;
  return stats;
}

void Inspector::settle() {
  if (options_.alignment != Alignment::best_fit) return;
  RigidTransform transform;
  std::vector<ProbePoint> all;
  {
    std::lock_guard lock(mutex_);
    if (levels_.empty()) return;
    transform = transform_;
    for (const auto& [z, level] : levels_) all.insert(all.end(), level.points->begin(), level.points->end());
  }
  if (all.empty()) return;
  FitResult fit = fit_to_nominal(*nominal_, all, transform, options_.fit);
  std::lock_guard lock(mutex_);
  steps_ += fit.iterations;
  fit.iterations = steps_;
  transform_ = fit.transform;
  fit_ = fit;
  settled_ = true;
  ++revision_;
}

Inspection Inspector::inspection() const {
  struct Entry {
    double z;
    Level level;
  };
  std::vector<Entry> entries;
  RigidTransform transform;
  FitResult fit;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [z, level] : levels_) entries.push_back({z, level});
    transform = transform_;
    fit = fit_;
  }
  Inspection out;
  out.alignment = options_.alignment;
  out.transform = transform;
  out.tolerance = options_.tolerance;
  std::vector<double> all;
  std::vector<Point3> aligned;
  std::vector<double> values;
  for (auto& entry : entries) {
    Level& level = entry.level;
    const RigidTransform moved = transform * level.computed_under.inverse();
    if (moved.displacement_bound(nominal_->bounds().min, nominal_->bounds().max) > options_.drift_mm) {
      level.deviations = std::make_shared<const std::vector<PointDeviation>>(deviations(*nominal_, *level.points, transform));
      values.clear();
      for (const auto& d : *level.deviations) values.push_back(d.deviation);
      level.stats = deviation_stats(values, options_.tolerance);
      level.computed_under = transform;
    }
    for (const auto& d : *level.deviations) {
      all.push_back(d.deviation);
      aligned.push_back(transform.apply(d.surface));
    }
    out.levels.push_back({entry.z, level.stats, *level.deviations});
  }
  out.overall = deviation_stats(all, options_.tolerance);
  out.fit = fit;
  if (options_.alignment == Alignment::none) {
    out.fit.rms_mm = out.overall.rms;
    out.fit.inlier_rms_mm = out.overall.rms;
  }
  out.coverage = measure_coverage(*nominal_, aligned, options_.coverage_radius_mm);
  if (options_.alignment == Alignment::best_fit && !entries.empty()) {
    bool settled = false;
    {
      std::lock_guard lock(mutex_);
      settled = settled_;
    }
    if (!settled) out.warnings.push_back("the best fit is still moving with each level; it settles when the scan ends");
    else if (!fit.converged) out.warnings.push_back("the best fit did not converge in " + std::to_string(fit.iterations) + " iterations");
    if (fit.constrained < 6)
      out.warnings.push_back("the hits pin down only " + std::to_string(fit.constrained) +
                             " of the 6 directions of the best fit; the others stay at the placement");
  }
  // Recomputed levels are kept for the next reader when nothing moved since.
  {
    std::lock_guard lock(mutex_);
    for (const auto& entry : entries) {
      auto it = levels_.find(entry.z);
      if (it != levels_.end() && it->second.points == entry.level.points &&
          it->second.deviations != entry.level.deviations && transform_.m == transform.m) {
        Level& kept = it->second;
        kept.deviations = entry.level.deviations;
        kept.stats = entry.level.stats;
        kept.computed_under = entry.level.computed_under;
      }
    }
  }
  return out;
}

std::vector<double> Inspector::deviations_of(const std::vector<Point3>& points) const {
  const RigidTransform transform = this->transform();
  std::vector<ProbePoint> probes;
  probes.reserve(points.size());
  for (const auto& p : points) probes.push_back({p, 0});
  std::vector<double> out;
  out.reserve(points.size());
  for (const auto& d : deviations(*nominal_, probes, transform)) out.push_back(d.deviation);
  return out;
}

RigidTransform Inspector::transform() const {
  std::lock_guard lock(mutex_);
  return transform_;
}

std::uint64_t Inspector::revision() const {
  std::lock_guard lock(mutex_);
  return revision_;
}

std::size_t Inspector::levels() const {
  std::lock_guard lock(mutex_);
  return levels_.size();
}

}  // namespace lamina::reconstruct
