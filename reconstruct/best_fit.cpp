#include "reconstruct/best_fit.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace lamina::reconstruct {

namespace {

using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;

Eigen::Vector3d to_eigen(const Point3& p) { return {p.x, p.y, p.z}; }

double median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

/// Every k-th point so that at most `limit` remain (all when limit is 0).
std::vector<ProbePoint> subsample(const std::vector<ProbePoint>& points, std::size_t limit) {
  if (limit == 0 || points.size() <= limit) return points;
  std::vector<ProbePoint> out;
  out.reserve(limit);
  for (std::size_t i = 0; i < limit; ++i) out.push_back(points[i * points.size() / limit]);
  return out;
}

struct Residuals {
  std::vector<double> e;            ///< signed distance minus radius, mm
  std::vector<Eigen::Vector3d> x;   ///< transformed points
  std::vector<Eigen::Vector3d> g;   ///< gradient of the distance at x (unit)
};

/// `exact`: how many of the hints are already the answers under `transform`.
void evaluate(const Nominal& nominal, const std::vector<ProbePoint>& points, const RigidTransform& transform,
              std::vector<ClosestPoint>& hints, Residuals& r, std::size_t exact = 0) {
  const std::size_t n = points.size();
  r.e.resize(n);
  r.x.resize(n);
  r.g.resize(n);
  const bool hinted = hints.size() == n;
  if (!hinted) hints.resize(n), exact = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Point3 x = transform.apply(points[i].position);
    const ClosestPoint c = i < exact ? hints[i] : hinted ? nominal.closest(x, hints[i]) : nominal.closest(x);
    hints[i] = c;
    r.e[i] = c.signed_distance - points[i].radius;
    r.x[i] = to_eigen(x);
    // The distance's gradient: from the closest point toward x, outward.
    const Eigen::Vector3d d = r.x[i] - to_eigen(c.point);
    r.g[i] = std::abs(c.signed_distance) > 1e-9 ? Eigen::Vector3d(d / c.signed_distance) : to_eigen(c.normal);
  }
}

/// Tukey's biweight of each residual, at 4.685 robust sigmas from their median.
std::vector<double> weights(const std::vector<double>& e, bool robust, double& kept) {
  std::vector<double> w(e.size(), 1.0);
  kept = 1;
  if (!robust || e.empty()) return w;
  const double centre = median(e);
  std::vector<double> spread(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) spread[i] = std::abs(e[i] - centre);
  const double sigma = std::max(1.4826 * median(spread), 1e-5);
  const double c = 4.685 * sigma;
  std::size_t nonzero = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    const double u = (e[i] - centre) / c;
    w[i] = std::abs(u) < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
    nonzero += w[i] > 0;
  }
  kept = static_cast<double>(nonzero) / static_cast<double>(e.size());
  return w;
}

double rms(const std::vector<double>& e, const std::vector<double>* w = nullptr) {
  double sum = 0, count = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    if (w && (*w)[i] <= 0) continue;
    sum += e[i] * e[i];
    count += 1;
  }
  return count > 0 ? std::sqrt(sum / count) : 0.0;
}

double median_abs(const std::vector<double>& e) {
  std::vector<double> a(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) a[i] = std::abs(e[i]);
  return median(std::move(a));
}

RigidTransform from_rotation(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation) {
  RigidTransform t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) t.m[static_cast<std::size_t>(4 * i + j)] = rotation(i, j);
    t.m[static_cast<std::size_t>(4 * i + 3)] = translation(i);
  }
  return t;
}

/// Median absolute residual of a fit (its score among starts), on its own points.
double score(const Nominal& nominal, const std::vector<ProbePoint>& points, const RigidTransform& transform) {
  std::vector<ClosestPoint> hints;
  Residuals r;
  evaluate(nominal, points, transform, hints, r);
  return median_abs(r.e);
}

}  // namespace

std::string_view to_string(FitStart start) noexcept {
  switch (start) {
    case FitStart::placement: return "placement";
    case FitStart::principal_axes: return "principal-axes";
    case FitStart::automatic: return "auto";
  }
  return "?";
}

FitResult fit_to_nominal(const Nominal& nominal, const std::vector<ProbePoint>& all_points, const RigidTransform& start,
                         const FitOptions& options, std::vector<ClosestPoint>* hints_in) {
  if (all_points.empty()) throw InspectionError("best fit: no points to fit");
  const std::vector<ProbePoint> points = subsample(all_points, options.max_points);
  std::vector<ClosestPoint> own_hints;
  std::vector<ClosestPoint>& hints = hints_in && points.size() == all_points.size() ? *hints_in : own_hints;
  FitResult result;
  result.transform = start;
  Residuals r;
  std::vector<double> w;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    evaluate(nominal, points, result.transform, hints, r, iteration == 0 ? options.exact_hints : 0);
    w = weights(r.e, options.robust, result.inliers);
    // Linearised about the weighted centroid, rotations scaled by the
    // points' spread so that all six unknowns are in mm.
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    double total = 0;
    for (std::size_t i = 0; i < points.size(); ++i) centre += w[i] * r.x[i], total += w[i];
    if (!(total > 0)) break;
    centre /= total;
    double spread = 0;
    for (std::size_t i = 0; i < points.size(); ++i) spread += w[i] * (r.x[i] - centre).squaredNorm();
    const double length = std::max(std::sqrt(spread / total), 1e-6);
    Matrix6 a = Matrix6::Zero();
    Vector6 b = Vector6::Zero();
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (w[i] <= 0) continue;
      Vector6 j;
      j.head<3>() = (r.x[i] - centre).cross(r.g[i]) / length;
      j.tail<3>() = r.g[i];
      a.noalias() += w[i] * j * j.transpose();
      b.noalias() += w[i] * r.e[i] * j;
    }
    const Eigen::SelfAdjointEigenSolver<Matrix6> eigen(a);
    const Vector6 lambda = eigen.eigenvalues();
    const double largest = lambda.maxCoeff();
    Vector6 step = Vector6::Zero();
    result.constrained = 0;
    for (int k = 0; k < 6; ++k) {
      if (!(lambda(k) > options.degenerate_ratio * largest)) continue;  // a direction the points leave free
      ++result.constrained;
      const auto v = eigen.eigenvectors().col(k);
      step -= (v.dot(b) / lambda(k)) * v;
    }
    const Eigen::Vector3d omega = step.head<3>() / length;
    const Eigen::Vector3d tau = step.tail<3>();
    const double angle = omega.norm();
    const Eigen::Matrix3d rotation =
        angle > 0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    // x -> R (x - c) + c + tau, after the transform so far.
    const RigidTransform delta = from_rotation(rotation, centre - rotation * centre + tau);
    result.transform = delta * result.transform;
    ++result.iterations;
    if (angle < options.rotation_tolerance_rad && tau.norm() < options.translation_tolerance_mm) {
      result.converged = true;
      break;
    }
  }
  if (options.final_evaluation || r.e.empty()) {
    evaluate(nominal, points, result.transform, hints, r);
    w = weights(r.e, options.robust, result.inliers);
  }
  result.rms_mm = rms(r.e);
  result.inlier_rms_mm = rms(r.e, &w);
  return result;
}

std::vector<RigidTransform> principal_axes_starts(const Nominal& nominal, const std::vector<ProbePoint>& points) {
  if (points.empty()) return {};
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) centroid += to_eigen(p.position);
  centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d d = to_eigen(p.position) - centroid;
    covariance += d * d.transpose();
  }
  covariance /= static_cast<double>(points.size());
  const auto moments = nominal.surface_covariance();
  Eigen::Matrix3d nominal_covariance;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) nominal_covariance(i, j) = moments[static_cast<std::size_t>(3 * i + j)];
  // Eigenvalues come in increasing order in both: axis k onto axis k.
  const Eigen::Matrix3d scan_axes = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvectors();
  const Eigen::Matrix3d nominal_axes = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(nominal_covariance).eigenvectors();
  const Eigen::Vector3d nominal_centroid = to_eigen(nominal.surface_centroid());
  std::vector<RigidTransform> starts;
  for (int signs = 0; signs < 8; ++signs) {
    const Eigen::Vector3d s(signs & 1 ? -1 : 1, signs & 2 ? -1 : 1, signs & 4 ? -1 : 1);
    const Eigen::Matrix3d rotation = nominal_axes * s.asDiagonal() * scan_axes.transpose();
    if (rotation.determinant() < 0) continue;
    starts.push_back(from_rotation(rotation, nominal_centroid - rotation * centroid));
  }
  return starts;
}

FitResult best_fit(const Nominal& nominal, const std::vector<ProbePoint>& points, const RigidTransform& placement,
                   FitStart start, const FitOptions& options) {
  if (points.empty()) throw InspectionError("best fit: no points to fit");
  if (start == FitStart::placement) return fit_to_nominal(nominal, points, placement, options);
  // Each start is fitted on a small subsample first; the best goes on to
  // the full fit. The placement is kept unless another start fits clearly
  // better: a part with a symmetry fits several ways equally well, and the
  // placement is what the operator meant.
  FitOptions screening = options;
  screening.max_points = std::min<std::size_t>(options.max_points == 0 ? 1500 : options.max_points, 1500);
  screening.max_iterations = std::min(options.max_iterations, 30);  // a wrong start wanders: enough to tell
  const std::vector<ProbePoint> few = subsample(points, screening.max_points);
  struct Candidate {
    RigidTransform transform;
    FitStart start;
    double score;
    int iterations;
  };
  std::vector<Candidate> candidates;
  if (start == FitStart::automatic) {
    const FitResult fit = fit_to_nominal(nominal, few, placement, screening);
    candidates.push_back({fit.transform, FitStart::placement, score(nominal, few, fit.transform), fit.iterations});
  }
  for (const auto& axes : principal_axes_starts(nominal, points)) {
    const FitResult fit = fit_to_nominal(nominal, few, axes, screening);
    candidates.push_back({fit.transform, FitStart::principal_axes, score(nominal, few, fit.transform), fit.iterations});
  }
  const Candidate* best = &candidates.front();
  for (const auto& c : candidates)
    if (c.score < best->score) best = &c;
  if (start == FitStart::automatic && best->start != FitStart::placement &&
      !(best->score < 0.8 * candidates.front().score))
    best = &candidates.front();
  FitResult result = fit_to_nominal(nominal, points, best->transform, options);
  result.start = best->start;
  result.iterations += best->iterations;  // the screening steps on the way there count too
  return result;
}

}  // namespace lamina::reconstruct
