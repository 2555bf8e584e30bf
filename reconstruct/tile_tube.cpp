#include "reconstruct/tile_tube.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "reconstruct/polygon_util.hpp"

namespace lamina::reconstruct {
namespace {

double triangle_area(const Point2& p, double zp, const Point2& q, double zq, const Point2& r, double zr) {
  const double ux = q.x - p.x, uy = q.y - p.y, uz = zq - zp;
  const double vx = r.x - p.x, vy = r.y - p.y, vz = zr - zp;
  const double cx = uy * vz - uz * vy, cy = uz * vx - ux * vz, cz = ux * vy - uy * vx;
  return 0.5 * std::sqrt(cx * cx + cy * cy + cz * cz);
}

// Normalised arc length at each vertex, starting at `start`; size n + 1, last = 1.
std::vector<double> arc_parameters(const std::vector<Point2>& p, std::size_t start) {
  const std::size_t n = p.size();
  std::vector<double> t(n + 1, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    const Point2& a = p[(start + k) % n];
    const Point2& b = p[(start + k + 1) % n];
    t[k + 1] = t[k] + std::hypot(b.x - a.x, b.y - a.y);
  }
  const double total = t[n] > 0 ? t[n] : 1.0;
  for (double& v : t) v /= total;
  return t;
}

}  // namespace

double tile_tube(const std::vector<Point2>& lower, double z_lower, std::uint32_t lower_base,
                 const std::vector<Point2>& upper, double z_upper, std::uint32_t upper_base, SlabMesh& out,
                 const TubeOptions& options) {
  const std::size_t m = lower.size(), n = upper.size();
  // Start: the upper point closest to lower[0] with the centroids aligned.
  const Point2 cl = centroid(lower), cu = centroid(upper);
  const Point2 target{lower[0].x - cl.x + cu.x, lower[0].y - cl.y + cu.y};
  std::size_t start = 0;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t j = 0; j < n; ++j) {
    const double d = std::hypot(upper[j].x - target.x, upper[j].y - target.y);
    if (d < best) best = d, start = j;
  }
  const std::vector<double> ta = arc_parameters(lower, 0), tb = arc_parameters(upper, start);
  auto b_ref = [&](std::size_t j) { return k_upper_vertex | (upper_base + static_cast<std::uint32_t>((start + j) % n)); };
  auto a_ref = [&](std::size_t i) { return k_lower_vertex | (lower_base + static_cast<std::uint32_t>(i % m)); };

  // Band of columns per row around the arc-length correspondence.
  const std::size_t w = std::max<std::size_t>(options.band, std::max(m, n) / 250 + 2);
  // Scratch reused between calls: the DP grid of a 10,000-point tube is a
  // few MB, and fresh pages for it would cost more than the DP itself.
  thread_local std::vector<std::size_t> lo, hi, offset;
  thread_local std::vector<double> cost;
  thread_local std::vector<unsigned char> from_lower;
  // Both contours unrolled from their start and closed (a[m] = a[0],
  // b[n] = b[0]): the DP reads them without index wrapping.
  thread_local std::vector<Point2> a, b;
  a.assign(lower.begin(), lower.end());
  a.push_back(lower[0]);
  b.assign(upper.begin() + static_cast<std::ptrdiff_t>(start), upper.end());
  b.insert(b.end(), upper.begin(), upper.begin() + static_cast<std::ptrdiff_t>(start) + 1);
  if (options.align_centroids)
    for (Point2& p : b) p = {p.x - cu.x + cl.x, p.y - cu.y + cl.y};
  lo.assign(m + 1, 0);
  hi.assign(m + 1, 0);
  std::size_t j_star = 0;
  for (std::size_t i = 0; i <= m; ++i) {
    while (j_star < n && std::abs(tb[j_star + 1] - ta[i]) <= std::abs(tb[j_star] - ta[i])) ++j_star;
    lo[i] = j_star > w ? j_star - w : 0;
    hi[i] = std::min(n, j_star + w);
  }
  lo[0] = 0;
  hi[m] = n;
  for (std::size_t i = 1; i <= m; ++i) {
    hi[i] = std::max(hi[i], hi[i - 1]);
    lo[i] = std::min(lo[i], hi[i - 1]);
  }
  for (std::size_t i = m; i-- > 0;) lo[i] = std::min(lo[i], lo[i + 1]);

  // cost[i][j - lo[i]]: least area of a tiling from (0,0) to (i,j).
  // from_lower: the last step advanced along the lower contour.
  //
  // A rung (i, j) is the edge a[i % m] - b[j % n]: a path that runs along
  // j = 0 to row i1 and reaches j = n at row i2 <= i1 (or along i = 0 to
  // column j1 and reaches i = m at j2 <= j1) uses one rung twice, and the
  // tube is not a manifold there (a tiny contour beside a larger one: the
  // fan of one point over the whole other contour). Such a path is tiled
  // again with the seam fixed: the path leaves (0, 0) along the lower
  // contour and enters (m, n) along the upper one, so i1 = 0 < i2 = m and
  // j1 = 0 < j2.
  offset.assign(m + 2, 0);
  for (std::size_t i = 0; i <= m; ++i) offset[i + 1] = offset[i] + (hi[i] - lo[i] + 1);
  const double inf = std::numeric_limits<double>::infinity();
  auto at = [&](std::size_t i, std::size_t j) { return offset[i] + (j - lo[i]); };
  std::vector<std::array<VertexRef, 3>> band, first_band;
  double total = 0, first_total = 0;
  for (int seam_fixed = 0; seam_fixed < 2; ++seam_fixed) {
    cost.assign(offset[m + 1], inf);
    from_lower.assign(offset[m + 1], 0);
    cost[at(0, 0)] = 0;
    // With the seam fixed: no (0, j > 0), no (i < m, n), no (m, 0).
    auto allowed = [&](std::size_t i, std::size_t j) {
      return !seam_fixed || ((i > 0 || j == 0) && (j < n || i == m) && (i < m || j > 0));
    };
    // The triangle areas of a row are computed first, in loops without
    // dependencies between cells (the compiler vectorises them); the DP pass
    // then only adds and compares. The areas are the same numbers as
    // computed inside the DP, so is the tiling.
    thread_local std::vector<double> down, side;
    for (std::size_t i = 0; i <= m; ++i) {
      // Cells of row i and, for the step along the lower contour, of row
      // i - 1, indexed by j: lo[i - 1] <= lo[i] by construction. (Unsigned
      // wrap-around keeps base + j in range.)
      const std::size_t first = lo[i], last = hi[i], width = last - first + 1;
      const std::size_t base = offset[i] - first;
      const std::size_t prev_base = i > 0 ? offset[i - 1] - lo[i - 1] : 0;
      const std::size_t down_last = i > 0 ? std::min(last, hi[i - 1]) : 0;
      down.resize(width);
      side.resize(width);
      const Point2 ai = a[i], ah = a[i > 0 ? i - 1 : 0];
      const Point2* bj = b.data() + first;
      double* const down_area = down.data();
      double* const side_area = side.data();
      const std::size_t down_width = i > 0 ? down_last + 1 - first : 0;
      for (std::size_t k = 0; k < down_width; ++k)
        down_area[k] = triangle_area(ah, z_lower, ai, z_lower, bj[k], z_upper);
      for (std::size_t k = 1; k < width; ++k)
        side_area[k] = triangle_area(ai, z_lower, bj[k], z_upper, bj[k - 1], z_upper);
      for (std::size_t j = first; j <= last; ++j) {
        double c = cost[base + j];
        unsigned char s = from_lower[base + j];
        if (i > 0 && j <= down_last) {
          const double prev = cost[prev_base + j];
          if (prev < inf) {
            const double v = prev + down[j - first];
            if (v < c) c = v, s = 1;
          }
        }
        if (j > first) {
          const double prev = cost[base + j - 1];
          if (prev < inf) {
            const double v = prev + side[j - first];
            if (v < c) c = v, s = 0;
          }
        }
        if (!allowed(i, j)) c = inf;
        cost[base + j] = c;
        from_lower[base + j] = s;
      }
    }
    if (seam_fixed && !(cost[at(m, n)] < inf)) {  // the band leaves no such path: keep the first
      band = std::move(first_band);
      total = first_total;
      break;
    }
    // Walk back from (m, n), noting where the path meets the borders.
    band.clear();
    band.reserve(m + n);
    std::size_t i = m, j = n;
    std::size_t last_i_on_j0 = 0, first_i_on_jn = m, last_j_on_i0 = 0, first_j_on_im = n;
    while (i > 0 || j > 0) {
      if (j == 0) last_i_on_j0 = std::max(last_i_on_j0, i);
      if (j == n) first_i_on_jn = std::min(first_i_on_jn, i);
      if (i == 0) last_j_on_i0 = std::max(last_j_on_i0, j);
      if (i == m) first_j_on_im = std::min(first_j_on_im, j);
      if (from_lower[at(i, j)] && i > 0) {
        band.push_back({a_ref(i - 1), a_ref(i), b_ref(j)});
        --i;
      } else {
        band.push_back({a_ref(i), b_ref(j), b_ref(j - 1)});
        --j;
      }
    }
    const bool rung_twice = (last_i_on_j0 > 0 && first_i_on_jn <= last_i_on_j0) ||
                            (last_j_on_i0 > 0 && first_j_on_im <= last_j_on_i0) || first_i_on_jn == 0 || first_j_on_im == 0;
    total = cost[at(m, n)];
    if (!rung_twice || seam_fixed || m < 2 || n < 2) break;
    first_band = band;
    first_total = total;
  }
  out.triangles.insert(out.triangles.end(), band.rbegin(), band.rend());
  return total;
}

}  // namespace lamina::reconstruct
