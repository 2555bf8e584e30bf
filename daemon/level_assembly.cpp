#include "daemon/level_assembly.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <optional>
#include <unordered_map>

#include "reconstruct/geometry.hpp"

namespace lamina::daemon {

using reconstruct::Point2;

namespace {

// sqrt, not std::hypot: coordinates are machine mm, far from overflow, and
// hypot's scaling was a tenth of the assembly's time.
double distance(const Point2& a, const Point2& b) {
  const double dx = a.x - b.x, dy = a.y - b.y;
  return std::sqrt(dx * dx + dy * dy);
}

double distance_to_segment(const Point2& p, const Point2& a, const Point2& b) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((p.x - a.x) * dx + (p.y - a.y) * dy) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  return distance(p, {a.x + t * dx, a.y + t * dy});
}

/// Uniform grid over the plane for neighbour queries within one cell size.
class Grid {
public:
  Grid(const std::vector<Point2>& points, double cell) : points_(points), cell_(cell) {}
  void insert(std::uint32_t i) { cells_[key(points_[i])].push_back(i); }
  void remove(std::uint32_t i) {
    auto& cell = cells_[key(points_[i])];
    cell.erase(std::find(cell.begin(), cell.end(), i));
  }
  /// The nearest inserted point within `radius` (<= cell size) of p, or -1.
  std::int64_t nearest(const Point2& p, double radius) const {
    std::int64_t best = -1;
    double best_d = radius;
    const std::int64_t cx = coord(p.x), cy = coord(p.y);
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        const auto it = cells_.find(pack(cx + dx, cy + dy));
        if (it == cells_.end()) continue;
        for (std::uint32_t j : it->second) {
          const double d = distance(p, points_[j]);
          if (d <= best_d && (best < 0 || d < best_d || j < best)) best_d = d, best = j;
        }
      }
    return best;
  }

private:
  std::int64_t coord(double v) const { return static_cast<std::int64_t>(std::floor(v / cell_)); }
  static std::uint64_t pack(std::int64_t x, std::int64_t y) {
    return (static_cast<std::uint64_t>(x) << 32) ^ (static_cast<std::uint64_t>(y) & 0xFFFFFFFFu);
  }
  std::uint64_t key(const Point2& p) const { return pack(coord(p.x), coord(p.y)); }
  const std::vector<Point2>& points_;
  double cell_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> cells_;
};

using Chain = std::vector<std::uint32_t>;

/// Greedy nearest-neighbour chains over unordered points.
std::vector<Chain> chain_unordered(const std::vector<Point2>& points, double gap) {
  Grid grid(points, gap);
  for (std::uint32_t i = 0; i < points.size(); ++i) grid.insert(i);
  std::vector<std::uint32_t> order(points.size());
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return points[a].x != points[b].x ? points[a].x < points[b].x : points[a].y < points[b].y;
  });
  std::vector<bool> used(points.size(), false);
  std::vector<Chain> chains;
  for (std::uint32_t start : order) {
    if (used[start]) continue;
    Chain chain{start};
    used[start] = true;
    grid.remove(start);
    for (int side = 0; side < 2; ++side) {
      while (true) {
        const std::int64_t next = grid.nearest(points[chain.back()], gap);
        if (next < 0) break;
        chain.push_back(static_cast<std::uint32_t>(next));
        used[next] = true;
        grid.remove(static_cast<std::uint32_t>(next));
      }
      std::reverse(chain.begin(), chain.end());  // then grow from the other end
    }
    chains.push_back(std::move(chain));
  }
  return chains;
}

/// Splits points in probing order at every step longer than gap, and where
/// a contour the walk followed has come back round to its first hit: a trace
/// closes when its next touch would reach its first point (that touch is not
/// kept), so a hit that steps away from there, further than the closing edge
/// and not nearer the first hit, is the next contour's first. Without that,
/// a contour followed next to the one before (a neighbouring branch, a hole,
/// the far side of a slot) within the gap threshold joined it in one chain
/// whose two bridging edges cross.
std::vector<Chain> chain_ordered(const std::vector<Point2>& points, double gap, double spacing,
                                 std::size_t min_points) {
  std::vector<Chain> chains;
  double travelled = 0, farthest = 0;
  for (std::uint32_t i = 0; i < points.size(); ++i) {
    bool split = chains.empty();
    if (!split) {
      const Chain& c = chains.back();
      const Point2& first = points[c.front()];
      const Point2& last = points[c.back()];
      const double step = distance(last, points[i]);
      if (step > gap) {
        split = true;
      } else if (c.size() >= min_points && travelled > 3 * spacing && farthest > 2 * spacing) {
        const double closing = distance(last, first);
        split = closing <= gap && closing < step && distance(points[i], first) > closing;
      }
      if (!split) travelled += step;
    }
    if (split) chains.emplace_back(), travelled = farthest = 0;
    chains.back().push_back(i);
    farthest = std::max(farthest, distance(points[i], points[chains.back().front()]));
  }
  return chains;
}

/// Contours the walk followed twice (a second trace begun on a wall a first
/// one had followed, from another start): the hits of the later one that lie
/// on the earlier one's wall (within half a spacing of its polygon, probed
/// toward the same material as its hits there) are touches of that wall and
/// go into its polygon at their place along it. The two traces otherwise
/// cross each other at every other hit, and the skin refuses the level. A
/// different wall that near (the far side of a slot, a neighbouring branch)
/// has its material on the other side and is left alone. The later trace's
/// hits off the wall (where it went on elsewhere) are returned as stragglers.
std::size_t fold_retraces(std::vector<Chain>& closed, const std::vector<Point2>& p, const std::vector<Point2>& toward,
                          double spacing, std::vector<Chain>& left) {
  const double tolerance = 0.5 * spacing;
  auto known = [&](std::uint32_t i) { return toward[i].x != 0 || toward[i].y != 0; };
  // Probing order: the trace begun first keeps its place.
  std::sort(closed.begin(), closed.end(), [](const Chain& a, const Chain& b) {
    return *std::min_element(a.begin(), a.end()) < *std::min_element(b.begin(), b.end());
  });
  std::size_t folded = 0;
  std::vector<Chain> kept;
  for (Chain& chain : closed) {
    bool merged = false;
    for (Chain& earlier : kept) {
      struct Placed {
        std::size_t edge;
        double t;
        std::uint32_t hit;
      };
      std::vector<Placed> on_wall;
      Chain off_wall;
      const std::size_t n = earlier.size();
      for (std::uint32_t i : chain) {
        double best = tolerance;
        std::optional<Placed> at;
        if (known(i))
          for (std::size_t e = 0; e < n; ++e) {
            const Point2& a = p[earlier[e]];
            const Point2& b = p[earlier[(e + 1) % n]];
            const double d = distance_to_segment(p[i], a, b);
            if (d >= best) continue;
            const Point2 side{toward[earlier[e]].x + toward[earlier[(e + 1) % n]].x,
                              toward[earlier[e]].y + toward[earlier[(e + 1) % n]].y};
            if (toward[i].x * side.x + toward[i].y * side.y <= 0) continue;
            const double dx = b.x - a.x, dy = b.y - a.y, len2 = dx * dx + dy * dy;
            const double t = len2 > 0 ? std::clamp(((p[i].x - a.x) * dx + (p[i].y - a.y) * dy) / len2, 0.0, 1.0) : 0;
            best = d, at = Placed{e, t, i};
          }
        if (at) on_wall.push_back(*at);
        else off_wall.push_back(i);
      }
      if (2 * on_wall.size() < chain.size()) continue;
      // Into the earlier polygon from its last edge back, each edge's new
      // points in their order along it.
      std::sort(on_wall.begin(), on_wall.end(), [](const Placed& a, const Placed& b) {
        return a.edge != b.edge ? a.edge > b.edge : a.t > b.t;
      });
      for (const Placed& q : on_wall) earlier.insert(earlier.begin() + static_cast<std::ptrdiff_t>(q.edge + 1), q.hit);
      if (!off_wall.empty()) left.push_back(std::move(off_wall));
      ++folded;
      merged = true;
      break;
    }
    if (!merged) kept.push_back(std::move(chain));
  }
  closed = std::move(kept);
  return folded;
}

/// Joins chains end to end or closes them, cheapest first; a chain whose ends
/// are within `gap` closes at once. Returns the closed chains; `left` gets
/// the fragments too short to close.
std::vector<Chain> close_chains(std::vector<Chain> open, const std::vector<Point2>& p, double gap,
                                std::size_t min_points, std::vector<Chain>& left) {
  std::vector<Chain> closed;
  auto ends_distance = [&](const Chain& c) { return distance(p[c.front()], p[c.back()]); };
  for (auto it = open.begin(); it != open.end();) {
    if (it->size() >= min_points && ends_distance(*it) <= gap) {
      closed.push_back(std::move(*it));
      it = open.erase(it);
    } else {
      ++it;
    }
  }
  // Short fragments would only make spurious joins: fold them in later.
  for (auto it = open.begin(); it != open.end();) {
    if (it->size() < min_points && open.size() > 64) {
      left.push_back(std::move(*it));
      it = open.erase(it);
    } else {
      ++it;
    }
  }
  while (!open.empty()) {
    double best = std::numeric_limits<double>::infinity();
    std::size_t a = 0, b = 0;
    int how = -1;  // 0 close a; 1..4 join a with b (end combination)
    for (std::size_t i = 0; i < open.size(); ++i) {
      if (open[i].size() >= min_points && ends_distance(open[i]) < best) best = ends_distance(open[i]), a = i, how = 0;
      for (std::size_t j = i + 1; j < open.size(); ++j) {
        const double d[4] = {distance(p[open[i].back()], p[open[j].front()]),
                             distance(p[open[i].back()], p[open[j].back()]),
                             distance(p[open[i].front()], p[open[j].front()]),
                             distance(p[open[i].front()], p[open[j].back()])};
        for (int k = 0; k < 4; ++k)
          if (d[k] < best) best = d[k], a = i, b = j, how = k + 1;
      }
    }
    if (how < 0) break;  // only short fragments without partners remain
    if (how == 0) {
      closed.push_back(std::move(open[a]));
      open.erase(open.begin() + static_cast<std::ptrdiff_t>(a));
      continue;
    }
    Chain& first = open[a];
    Chain second = std::move(open[b]);
    if (how == 2 || how == 4) std::reverse(second.begin(), second.end());
    if (how <= 2) {
      first.insert(first.end(), second.begin(), second.end());
    } else {
      std::reverse(first.begin(), first.end());
      first.insert(first.end(), second.begin(), second.end());
    }
    open.erase(open.begin() + static_cast<std::ptrdiff_t>(b));
  }
  for (auto& c : open) left.push_back(std::move(c));
  return closed;
}

}  // namespace

reconstruct::RawLevel AssembledLevel::raw() const {
  reconstruct::RawLevel level;
  level.z = z;
  for (const auto& c : contours) level.contours.push_back({c.points, 0});
  return level;
}

AssembledLevel assemble_level(const std::vector<LevelHit>& hits, double z, const PlaneFrame& frame,
                              const AssemblyOptions& options) {
  AssembledLevel out;
  out.z = z;
  out.hits = hits.size();
  const double spacing = options.point_spacing > 0 ? options.point_spacing : 1.0;
  const double gap = std::max(options.gap_factor, 1.0) * spacing;
  const double spike = options.outlier_distance > 0 ? options.outlier_distance : 1.5 * spacing;
  const std::size_t min_points = std::max<std::size_t>(options.min_points, 3);

  // Project, drop non-finite hits, merge duplicates.
  std::vector<Point2> points;
  std::vector<Point2> toward;
  points.reserve(hits.size());
  toward.reserve(hits.size());
  {
    std::vector<Point2> all;
    all.reserve(hits.size());
    for (const auto& h : hits) all.push_back(frame.to_plane(h.position));
    Grid grid(points, gap);
    const double duplicate = 0.01 * spacing;
    for (std::size_t i = 0; i < hits.size(); ++i) {
      const Point2 q = all[i];
      if (!std::isfinite(q.x) || !std::isfinite(q.y)) {
        ++out.outliers;
        continue;
      }
      if (grid.nearest(q, duplicate) >= 0) {
        ++out.duplicates;
        continue;
      }
      const Point2 d = frame.to_plane(hits[i].direction);
      const double len = std::sqrt(d.x * d.x + d.y * d.y);
      points.push_back(q);
      toward.push_back(len > 1e-9 && std::isfinite(len) ? Point2{d.x / len, d.y / len} : Point2{});
      grid.insert(static_cast<std::uint32_t>(points.size() - 1));
    }
  }

  std::vector<Chain> chains =
      options.ordered ? chain_ordered(points, gap, spacing, min_points) : chain_unordered(points, gap);
  std::vector<Chain> left;
  std::vector<Chain> closed = close_chains(std::move(chains), points, gap, min_points, left);
  out.retraced = fold_retraces(closed, points, toward, spacing, left);
  if (out.retraced > 0)
    out.warnings.push_back(std::to_string(out.retraced) +
                           " contour(s) followed twice: their hits merged into the first trace's contour");

  // Fold stragglers into the nearest edge of a contour, or call them outliers.
  for (const Chain& fragment : left)
    for (std::uint32_t i : fragment) {
      double best = gap;
      std::size_t best_chain = 0, best_edge = 0;
      bool found = false;
      for (std::size_t c = 0; c < closed.size(); ++c)
        for (std::size_t e = 0; e < closed[c].size(); ++e) {
          const double d = distance_to_segment(points[i], points[closed[c][e]],
                                               points[closed[c][(e + 1) % closed[c].size()]]);
          if (d < best) best = d, best_chain = c, best_edge = e, found = true;
        }
      if (!found) {
        ++out.outliers;
        continue;
      }
      auto& chain = closed[best_chain];
      chain.insert(chain.begin() + static_cast<std::ptrdiff_t>(best_edge + 1), i);
    }

  for (Chain& chain : closed) {
    // Near repeats: a hit within a quarter spacing of the one before it along
    // the contour adds nothing and can fold the polygon back on itself (an
    // arm's operator pressing "take point" again on the first point).
    for (std::size_t k = 0; chain.size() > min_points && k < chain.size();) {
      const Point2& prev = points[chain[(k + chain.size() - 1) % chain.size()]];
      if (distance(points[chain[k]], prev) < 0.25 * spacing) {
        chain.erase(chain.begin() + static_cast<std::ptrdiff_t>(k));
        ++out.duplicates;
      } else {
        ++k;
      }
    }
    // Spikes: a hit far off the line of its two neighbours, where the
    // contour without it runs smooth: each neighbour then lies close to the
    // line of its own neighbours (a spike goes out and comes back). The
    // contour's own bend (a curve's sagitta, a corner) is not a spike: its
    // hits stay off their lines when one of them goes. Without that second
    // test a spike distance below the bend ate every contour, one "spike"
    // after the next (0.05 mm on a 20 mm sphere probed every 3 mm, 2 mm on a
    // 40 mm box: no level left, the scan a fault).
    auto at = [&](std::size_t k) -> const Point2& { return points[chain[k % chain.size()]]; };
    for (bool removed = true; removed && chain.size() >= min_points;) {
      removed = false;
      for (std::size_t k = 0; k < chain.size() && chain.size() >= min_points; ++k) {
        const std::size_t n = chain.size();
        const double off = distance_to_segment(at(k), at(k + n - 1), at(k + 1));
        if (off <= spike) continue;
        const double bend = n < 5 ? 0
                                  : std::max(distance_to_segment(at(k + n - 1), at(k + n - 2), at(k + 1)),
                                             distance_to_segment(at(k + 1), at(k + n - 1), at(k + 2)));
        if (off > 2 * bend) {
          chain.erase(chain.begin() + static_cast<std::ptrdiff_t>(k));
          ++out.outliers;
          removed = true;
        }
      }
    }
    if (chain.size() < min_points) {
      out.outliers += chain.size();
      continue;
    }
    AssembledContour contour;
    for (std::uint32_t i : chain) contour.points.push_back(points[i]), contour.toward_material.push_back(toward[i]);
    const double area = std::fabs(reconstruct::signed_area(contour.points));
    const double length = reconstruct::perimeter(contour.points);
    if (area <= 1e-6 * length * length + 1e-12) {
      out.warnings.push_back("dropped " + std::to_string(chain.size()) + " collinear hits (no area)");
      out.outliers += chain.size();
      continue;
    }
    for (std::size_t k = 0; k < contour.points.size(); ++k)
      contour.largest_gap =
          std::max(contour.largest_gap, distance(contour.points[k], contour.points[(k + 1) % contour.points.size()]));
    if (contour.largest_gap > gap) {
      ++out.gaps;
      out.warnings.push_back("contour of " + std::to_string(contour.points.size()) + " hits closed across a gap of " +
                             std::to_string(contour.largest_gap) + " mm");
    }
    out.contours.push_back(std::move(contour));
  }
  if (out.outliers > 0) out.warnings.push_back(std::to_string(out.outliers) + " hits rejected as outliers");
  return out;
}

}  // namespace lamina::daemon
