#pragma once
// Survey: certifies the fences of a scan's search map (daemon/search_map.hpp)
// once its first level has found the part, before the next level.
//
// Each cluster of the first level's contours gets a fence: its points, a
// margin out, as a star-shaped polygon about their centre. The survey walks
// the fence, guarded at the travel feed, at every height from the lowest
// level to the highest, no more than 1.9 stylus radii apart (so the balls'
// sweeps overlap into a wall), stepping up at its first vertex. Where the
// walk meets the part (an overhang reaching out at some height), it traces
// the outline there (a coarse ContourTrace: guarded moves only), grows the
// fence past it and walks the new fence from the bottom again. A fence that
// is walked to the top without a contact is certified; fences that come to
// overlap merge. A fence that would leave the envelope, or does not settle
// after a bounded number of rounds, fails the survey: the scan then searches
// the whole region on every level.

#include <array>
#include <cstddef>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "daemon/contour_trace.hpp"
#include "daemon/planner.hpp"
#include "daemon/search_map.hpp"

namespace lamina::daemon {

class Survey {
public:
  /// `outlines`: the first level's outer contours (ball centres, plane);
  /// `low`, `high`: the lowest and highest level coordinates of the scan.
  Survey(const WalkOptions& options, const std::vector<std::vector<Point2>>& outlines, double low, double high,
         Vec3 at, SearchMap& map);

  std::optional<Step> next();
  void report(const StepReport& outcome);
  nlohmann::json summary() const;
  double margin() const noexcept { return margin_; }

private:
  enum class Action { none, enter, loop, ray, up, trace };
  enum class Stage { enter, loop, ray, up };  ///< what the fence being walked needs next
  void restart(std::size_t fence);
  void grow(Point2 p);
  void settle();  ///< after growing: merge, check, walk again
  bool fits(const Fence& fence) const;
  void merge_overlapping();
  void fail(const char* why);
  Vec3 at_height(Point2 p, double level) const { return o_.frame.to_machine(p, level); }
  Point2 plane(const Vec3& p) const { return o_.frame.to_plane(p); }

  WalkOptions o_;
  SearchMap& map_;
  std::vector<double> heights_;
  double margin_;
  Vec3 at_;
  std::size_t fence_ = 0;        ///< the fence being walked
  std::size_t height_ = 0;       ///< index into heights_
  std::size_t quarter_ = 0;      ///< at a height with rays: the quarter of the loop walked next
  /// Per height index: how far in from the centre each of the four rays met
  /// the part (0: it reached the centre), for the fence being walked.
  std::map<std::size_t, std::array<double, 4>> rays_;
  Stage stage_ = Stage::enter;
  Action action_ = Action::none;
  std::unique_ptr<ContourTrace> trace_;
  std::size_t restarts_ = 0, loops_ = 0, contacts_ = 0;
  bool done_ = false;
  const char* failure_ = nullptr;
};

}  // namespace lamina::daemon
