#include "reconstruct/inspect.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

namespace lamina::reconstruct {

namespace {

double median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

double distance(const Point3& a, const Point3& b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

std::string box_text(const Box3& box) {
  char text[160];
  std::snprintf(text, sizeof text, "[%.3f, %.3f, %.3f] - [%.3f, %.3f, %.3f] mm", box.min.x, box.min.y, box.min.z,
                box.max.x, box.max.y, box.max.z);
  return text;
}

std::size_t point_count(const InspectionInput& input) {
  std::size_t n = input.other.size();
  for (const auto& level : input.levels) n += level.points.size();
  return n;
}

std::vector<ProbePoint> all_points(const InspectionInput& input) {
  std::vector<ProbePoint> points;
  points.reserve(point_count(input));
  for (const auto& level : input.levels) points.insert(points.end(), level.points.begin(), level.points.end());
  points.insert(points.end(), input.other.begin(), input.other.end());
  return points;
}

}  // namespace

InspectionInput probe_points_of_mesh(const TriangleMesh& mesh) {
  std::map<double, std::vector<ProbePoint>> by_z;
  for (const auto& v : mesh.vertices) by_z[v.z].push_back({v, 0});
  InspectionInput input;
  for (auto& [z, points] : by_z) {
    if (points.size() >= 3) input.levels.push_back({z, std::move(points)});
    else input.other.insert(input.other.end(), points.begin(), points.end());
  }
  return input;
}

std::vector<PointDeviation> deviations(const Nominal& nominal, const std::vector<ProbePoint>& points,
                                       const RigidTransform& transform, std::vector<ClosestPoint>* hints) {
  const RigidTransform back = transform.inverse();
  const bool hinted = hints && hints->size() == points.size();
  if (hints && !hinted) hints->resize(points.size());
  std::vector<PointDeviation> out(points.size());
  std::optional<ClosestPoint> previous;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Point3 x = transform.apply(points[i].position);
    // Without hints, the previous point's answer: a level's hits come in
    // order along their contours, a millimetre or two apart.
    const ClosestPoint c = hinted ? nominal.closest(x, (*hints)[i]) : previous ? nominal.closest(x, *previous) : nominal.closest(x);
    previous = c;
    if (hints) (*hints)[i] = c;
    const double deviation = c.signed_distance - points[i].radius;
    // The touched surface point: from the nominal's closest point along the
    // direction to the ball centre, by the deviation.
    Point3 u = c.normal;
    if (std::abs(c.signed_distance) > 1e-12) {
      const double s = 1 / c.signed_distance;
      u = {(x.x - c.point.x) * s, (x.y - c.point.y) * s, (x.z - c.point.z) * s};
    }
    const Point3 surface{c.point.x + deviation * u.x, c.point.y + deviation * u.y, c.point.z + deviation * u.z};
    out[i] = {back.apply(surface), deviation};
  }
  return out;
}

double default_coverage_radius(const InspectionInput& input) {
  std::vector<double> gaps, steps;
  for (std::size_t i = 0; i + 1 < input.levels.size(); ++i) gaps.push_back(input.levels[i + 1].z - input.levels[i].z);
  for (const auto& level : input.levels)
    for (std::size_t k = 0; k + 1 < level.points.size(); ++k)
      steps.push_back(distance(level.points[k].position, level.points[k + 1].position));
  const double radius = std::max(median(gaps), median(steps));
  return radius > 0 ? radius : 1.0;
}

void check_overlap(const Nominal& nominal, const InspectionInput& input, const RigidTransform& placement) {
  Box3 scan;
  for (const auto& level : input.levels)
    for (const auto& p : level.points) scan.add(placement.apply(p.position));
  for (const auto& p : input.other) scan.add(placement.apply(p.position));
  if (scan.empty) throw InspectionError("the scan has no points to inspect");
  // A margin of a tenth of the nominal's size forgives a rough placement;
  // best-fit takes it from there.
  const double margin = std::max(1.0, 0.1 * nominal.bounds().diagonal());
  if (!scan.overlaps(nominal.bounds(), margin))
    throw InspectionError("the scan and the nominal do not overlap: scan " + box_text(scan) + ", nominal " +
                          box_text(nominal.bounds()) + "; check the nominal's placement ([inspect] place, --place)");
}

Inspection measure(const Nominal& nominal, const InspectionInput& input, const RigidTransform& transform,
                   const Tolerance& tolerance, double coverage_radius_mm) {
  check_tolerance(tolerance);
  Inspection out;
  out.transform = transform;
  out.tolerance = tolerance;
  std::vector<double> all;
  all.reserve(point_count(input));
  std::vector<Point3> aligned;  // surface points in the nominal's frame, for the coverage
  aligned.reserve(all.capacity());
  std::vector<double> values;
  auto collect = [&](const std::vector<PointDeviation>& points) {
    values.clear();
    for (const auto& p : points) {
      values.push_back(p.deviation);
      all.push_back(p.deviation);
      aligned.push_back(transform.apply(p.surface));
    }
  };
  for (const auto& level : input.levels) {
    LevelInspection result{level.z, {}, deviations(nominal, level.points, transform)};
    collect(result.points);
    result.stats = deviation_stats(values, tolerance);
    out.levels.push_back(std::move(result));
  }
  out.other = deviations(nominal, input.other, transform);
  collect(out.other);
  out.overall = deviation_stats(all, tolerance);
  out.fit.transform = transform;
  out.fit.rms_mm = out.overall.rms;
  out.fit.inlier_rms_mm = out.overall.rms;
  out.coverage = measure_coverage(nominal, aligned,
                                  coverage_radius_mm > 0 ? coverage_radius_mm : default_coverage_radius(input));
  // A scan far from the nominal is not an inspection of it.
  std::size_t near = 0;
  for (double d : all) near += std::abs(d) <= 1.0;
  if (!all.empty() && near < all.size() / 2) {
    char text[200];
    std::snprintf(text, sizeof text,
                  "only %.0f%% of the points lie within 1 mm of the nominal: is it the right nominal, and placed right?",
                  100.0 * static_cast<double>(near) / static_cast<double>(all.size()));
    out.warnings.push_back(text);
  }
  return out;
}

Inspection inspect(const Nominal& nominal, const InspectionInput& input, const InspectOptions& options) {
  check_tolerance(options.tolerance);
  check_overlap(nominal, input, options.placement);
  RigidTransform transform = options.placement;
  FitResult fit;
  if (options.alignment == Alignment::best_fit) {
    fit = best_fit(nominal, all_points(input), options.placement, options.start, options.fit);
    transform = fit.transform;
  }
  Inspection out = measure(nominal, input, transform, options.tolerance, options.coverage_radius_mm);
  out.alignment = options.alignment;
  if (options.alignment == Alignment::best_fit) {
    out.fit = fit;
    if (!fit.converged)
      out.warnings.push_back("the best fit did not converge in " + std::to_string(fit.iterations) + " iterations");
    if (fit.constrained < 6)
      out.warnings.push_back("the points pin down only " + std::to_string(fit.constrained) +
                             " of the 6 directions of the best fit; the others stay at the placement");
  }
  return out;
}

}  // namespace lamina::reconstruct
