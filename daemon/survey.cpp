#include "daemon/survey.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "daemon/plane_geometry.hpp"

namespace lamina::daemon {

using namespace plane;

namespace {

constexpr std::size_t k_max_restarts = 40;  // fence walks begun again before the survey gives up
constexpr std::size_t k_ray_every = 2;      // heights between rays in from the fence (the part's profile)

bool polygons_meet(const std::vector<Point2>& a, const std::vector<Point2>& b) {
  for (const auto& p : a)
    if (inside(p, b)) return true;
  for (const auto& p : b)
    if (inside(p, a)) return true;
  for (std::size_t i = 0, j = a.size() - 1; i < a.size(); j = i++)
    if (!crossings(a[j], a[i], b).empty()) return true;
  return false;
}

}  // namespace

Survey::Survey(const WalkOptions& options, const std::vector<std::vector<Point2>>& outlines, double low, double high,
               Vec3 at, SearchMap& map)
    : o_(options), map_(map), at_(at) {
  // A margin of one search line spacing and a radius: the fence stays clear
  // of the part it was drawn around, and the search lines inside reach it.
  margin_ = o_.min_feature + 2 * o_.stylus_radius;
  const double pitch = std::min(o_.level_spacing > 0 ? o_.level_spacing : 1.9 * o_.stylus_radius, 1.9 * o_.stylus_radius);
  const auto steps = static_cast<std::size_t>(std::max(1.0, std::ceil((high - low) / pitch - 1e-9)));
  for (std::size_t k = 0; k <= steps; ++k)
    heights_.push_back(low + (high - low) * static_cast<double>(k) / static_cast<double>(steps));
  // Clusters: outlines whose boxes come within two margins of each other.
  std::vector<std::size_t> root(outlines.size());
  std::iota(root.begin(), root.end(), 0);
  auto find = [&](std::size_t i) {
    while (root[i] != i) i = root[i] = root[root[i]];
    return i;
  };
  std::vector<reconstruct::BoundingBox> boxes;
  for (const auto& outline : outlines) boxes.push_back(reconstruct::bounding_box(outline));
  for (std::size_t i = 0; i < outlines.size(); ++i)
    for (std::size_t j = i + 1; j < outlines.size(); ++j) {
      auto a = boxes[i], b = boxes[j];
      a.x0 -= 2 * margin_, a.y0 -= 2 * margin_, a.x1 += 2 * margin_, a.y1 += 2 * margin_;
      if (a.overlaps(b)) root[find(i)] = find(j);
    }
  map_.fences.clear();
  map_.surveyed = map_.survey_failed = false;
  std::vector<std::size_t> fence_of(outlines.size(), SIZE_MAX);
  for (std::size_t i = 0; i < outlines.size(); ++i) {
    const std::size_t r = find(i);
    if (fence_of[r] == SIZE_MAX) fence_of[r] = map_.fences.size(), map_.fences.emplace_back();
  }
  // Each fence about the mean of its cluster's points.
  std::vector<std::pair<Point2, std::size_t>> sums(map_.fences.size(), {{0, 0}, 0});
  for (std::size_t i = 0; i < outlines.size(); ++i)
    for (const auto& p : outlines[i]) {
      auto& [sum, count] = sums[fence_of[find(i)]];
      sum = sum + p;
      ++count;
    }
  for (std::size_t f = 0; f < map_.fences.size(); ++f)
    map_.fences[f].centre = (1.0 / static_cast<double>(std::max<std::size_t>(1, sums[f].second))) * sums[f].first;
  for (std::size_t i = 0; i < outlines.size(); ++i)
    for (const auto& p : outlines[i]) map_.fences[fence_of[find(i)]].enclose(p, margin_);
  merge_overlapping();
  for (const auto& f : map_.fences)
    if (!fits(f)) fail("a fence around the part would leave the envelope");
  if (map_.fences.empty()) fail("the first level has no outer contour to fence");
}

bool Survey::fits(const Fence& fence) const {
  for (const auto& p : fence.polygon()) {
    for (double level : {heights_.front(), heights_.back()})
      if (!o_.envelope.contains(at_height(p, level))) return false;
    Vec3 top = at_height(p, heights_.back());
    top.z = o_.clearance_z;
    if (!o_.envelope.contains(top)) return false;
  }
  return true;
}

void Survey::merge_overlapping() {
  bool merged = true;
  while (merged) {
    merged = false;
    for (std::size_t i = 0; i < map_.fences.size() && !merged; ++i)
      for (std::size_t j = i + 1; j < map_.fences.size() && !merged; ++j) {
        const auto a = map_.fences[i].polygon(), b = map_.fences[j].polygon();
        if (!polygons_meet(a, b)) continue;
        Fence both;
        both.centre = 0.5 * (map_.fences[i].centre + map_.fences[j].centre);
        for (const auto& p : a) both.enclose(p, 0);
        for (const auto& p : b) both.enclose(p, 0);
        map_.fences[i] = both;
        map_.fences.erase(map_.fences.begin() + static_cast<long>(j));
        merged = true;
      }
  }
}

void Survey::fail(const char* why) {
  failure_ = why;
  done_ = true;
  map_.surveyed = false;
  map_.survey_failed = true;
  for (auto& f : map_.fences) f.certified = false;
}

void Survey::restart(std::size_t) {
  // Every fence again from the first: they may have merged.
  for (auto& f : map_.fences) f.certified = false;
  fence_ = 0;
  height_ = 0;
  quarter_ = 0;
  rays_.clear();
  map_.profiles.clear();
  stage_ = Stage::enter;
  if (++restarts_ > k_max_restarts) fail("the fences did not settle");
}

void Survey::grow(Point2 p) {
  ++contacts_;
  map_.fences[fence_].enclose(p, margin_);
}

void Survey::settle() {
  merge_overlapping();
  for (const auto& f : map_.fences)
    if (!fits(f)) return fail("a fence around the part would leave the envelope");
  restart(fence_);
}

std::optional<Step> Survey::next() {
  while (!done_) {
    if (trace_) {
      if (auto step = trace_->next()) {
        action_ = Action::trace;
        return step;
      }
      // Past the outline found there, a margin out.
      for (const auto& p : trace_->points()) map_.fences[fence_].enclose(p, margin_);
      trace_.reset();
      settle();
      continue;
    }
    while (fence_ < map_.fences.size() && map_.fences[fence_].certified) ++fence_;
    if (fence_ >= map_.fences.size()) {
      map_.surveyed = true;
      done_ = true;
      break;
    }
    const auto polygon = map_.fences[fence_].polygon();
    Step step;
    step.purpose = "survey";
    switch (stage_) {
      case Stage::enter: {
        // Over the top, and down the fence's first vertex to the lowest height.
        Vec3 up = at_, over = at_height(polygon[0], heights_.front());
        up.z = over.z = o_.clearance_z;
        step.travel.push_back({up, Leg::Kind::escape});
        step.travel.push_back({over, Leg::Kind::guarded});
        step.travel.push_back({at_height(polygon[0], heights_.front()), Leg::Kind::guarded, o_.stylus_radius});
        action_ = Action::enter;
        return step;
      }
      case Stage::loop: {
        // Round the fence; at every k_ray_every-th height a quarter at a
        // time, with a ray in toward the centre after each.
        const std::size_t n = polygon.size();
        const bool rays = height_ % k_ray_every == 0;
        const std::size_t first = rays ? quarter_ * n / 4 + 1 : 1, last = rays ? (quarter_ + 1) * n / 4 : n;
        for (std::size_t k = first; k <= last; ++k)
          step.travel.push_back({at_height(polygon[k % n], heights_[height_]), Leg::Kind::guarded,
                                 0.25 * o_.point_spacing});
        action_ = Action::loop;
        return step;
      }
      case Stage::ray: {
        const std::size_t n = polygon.size(), vertex = ((quarter_ + 1) * n / 4) % n;
        step.travel.push_back({at_height(map_.fences[fence_].centre, heights_[height_]), Leg::Kind::guarded, 0});
        step.travel.push_back({at_height(polygon[vertex], heights_[height_]), Leg::Kind::plain});
        action_ = Action::ray;
        return step;
      }
      case Stage::up:
        if (height_ + 1 >= heights_.size()) {  // walked to the top: nothing crosses it
          map_.fences[fence_].certified = true;
          // The rays of this (the certified) walk: the part's profile.
          if (map_.profiles.size() < map_.fences.size()) map_.profiles.resize(map_.fences.size());
          auto& profile = map_.profiles[fence_];
          profile.clear();
          for (const auto& [h, e] : rays_) profile.push_back({heights_[h], e[0] + e[2], e[1] + e[3]});
          rays_.clear();
          ++fence_;
          height_ = 0;
          quarter_ = 0;
          stage_ = Stage::enter;
          continue;
        }
        step.travel.push_back({at_height(polygon[0], heights_[height_ + 1]), Leg::Kind::guarded, o_.stylus_radius});
        action_ = Action::up;
        return step;
    }
  }
  return std::nullopt;
}

void Survey::report(const StepReport& outcome) {
  at_ = outcome.at;
  const Action action = action_;
  action_ = Action::none;
  if (action == Action::trace) {
    if (trace_) trace_->report(outcome);
    return;
  }
  if (action == Action::none || done_) return;
  if (outcome.kind == StepReport::Kind::refused) return fail("the machine refused a move of the survey");
  if (action == Action::ray) {
    // Rays start at vertices 1/4, 1/2, 3/4 and all the way round: angles
    // 90, 180, 270 and 0 degrees; stored as 0, 90, 180, 270.
    const Point2 centre = map_.fences[fence_].centre;
    const double extent = outcome.kind == StepReport::Kind::blocked ? distance(plane(outcome.contact), centre) : 0;
    rays_[height_][(quarter_ + 1) % 4] = extent;
    if (++quarter_ == 4) {
      quarter_ = 0;
      ++loops_;
      stage_ = Stage::up;
    } else {
      stage_ = Stage::loop;
    }
    return;
  }
  if (outcome.kind == StepReport::Kind::blocked) {
    if (action == Action::loop) {
      // The part reaches out here: trace its outline at this height.
      ++contacts_;
      const Point2 c = plane(outcome.contact), from = plane(outcome.at);
      trace_ = std::make_unique<ContourTrace>(o_, heights_[height_], c, unit(c - from), from, true);
      return;
    }
    grow(plane(outcome.contact));
    return settle();
  }
  switch (action) {
    case Action::enter: stage_ = Stage::loop; break;
    case Action::loop:
      if (height_ % k_ray_every == 0) {
        stage_ = Stage::ray;
      } else {
        ++loops_;
        stage_ = Stage::up;
      }
      break;
    case Action::up: ++height_, stage_ = Stage::loop; break;
    default: break;
  }
}

nlohmann::json Survey::summary() const {
  std::size_t certified = 0;
  for (const auto& f : map_.fences) certified += f.certified;
  nlohmann::json fences = nlohmann::json::array();
  for (const auto& f : map_.fences) {
    nlohmann::json polygon = nlohmann::json::array();
    for (const auto& p : f.polygon()) polygon.push_back({p.x, p.y});
    fences.push_back({{"centre", {f.centre.x, f.centre.y}}, {"certified", f.certified}, {"polygon", polygon}});
  }
  return {{"fences", fences},
          {"certified", certified},
          {"heights", heights_.size()},
          {"pitch_mm", heights_.size() > 1 ? heights_[1] - heights_[0] : 0.0},
          {"margin_mm", margin_},
          {"loops", loops_},
          {"restarts", restarts_},
          {"contacts", contacts_},
          {"failed", failure_ ? nlohmann::json(failure_) : nlohmann::json(nullptr)}};
}

}  // namespace lamina::daemon
