#pragma once
// What a table scan has found out about where the part can be, kept across
// its levels (the session owns one per run; the walks read and extend it).
//
// Fences. A fence is a closed polygon in the level plane around one cluster
// of the part (star-shaped about its centre: a radius per angle). The survey
// (daemon/survey.hpp) walks it, guarded, at every height of the scan, a ball
// diameter apart at most, and grows it wherever it meets the part: once it
// has been walked all the way up without a contact, no material crosses its
// wall. A body inside it stays inside, and a body outside it at some level
// is outside at every level: it stands on the table beside the others and
// the full search of the first level found it (it has a fence of its own).
// So a level need only be searched inside its fences: a piece born between
// two levels, wherever it is, lies inside one.
//
// Free columns. A lattice over the plane records, per cell, how far down the
// stylus has come from clearance height without meeting anything: at a
// level at or above that depth the column is free. Inside a contour's
// material a free column is a hole, reachable from above.

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::daemon {

using reconstruct::Point2;

struct Fence {
  static constexpr std::size_t k_bins = 32;  ///< radii per turn (11.25 degrees)
  Point2 centre;
  std::vector<double> radius = std::vector<double>(k_bins, 0.0);
  bool certified = false;        ///< walked at every height without meeting the part

  std::vector<Point2> polygon() const;
  bool contains(Point2 p) const;
  /// Grows the fence so that p lies at least `margin` inside it.
  void enclose(Point2 p, double margin);
  double max_radius() const;
};

struct FreeColumn {
  double free_to = 0;           ///< level coordinate the stylus came down to, free
  bool stopped = false;         ///< it met the part there (the column below is covered)
  /// It came down from clearance height: the whole column above free_to is
  /// free. (A descent from lower down says nothing of what is above it.)
  bool from_clearance = true;
};

/// The part's size at one height, as the survey's rays saw it: the width of
/// its sections across the fence's centre along two axes, mm (0: nothing met).
struct SectionProfile {
  double level = 0;
  double width_u = 0, width_v = 0;
  double perimeter() const;   ///< of the ellipse of those widths, mm
  double area() const;        ///< of that ellipse, mm^2
};

class SearchMap {
public:
  explicit SearchMap(double cell_mm = 3) : cell_(cell_mm) {}

  std::vector<Fence> fences;
  /// The fences are certified over the scan's heights: search inside them only.
  bool surveyed = false;
  /// The survey could not close its fences (the part reaches the envelope,
  /// or it would not converge): every level searches the whole region.
  bool survey_failed = false;

  /// True when p lies inside a certified fence (surveyed maps only).
  bool fenced(Point2 p) const;
  /// Per fence, by height (bottom up): what the survey's rays saw. Drives
  /// the estimate of the machine time still to go.
  std::vector<std::vector<SectionProfile>> profiles;
  /// The part's size at a level coordinate over all fences (interpolated
  /// between the rays' heights): perimeter mm and area mm^2, if any rays.
  struct SizeEstimate {
    double perimeter = 0, area = 0;
  };
  std::optional<SizeEstimate> size_at(double level) const;
  /// The area the search lines of a level cover: the fences' inside, mm^2.
  double fenced_area() const;

  // ---- free columns
  double cell() const noexcept { return cell_; }
  std::pair<long, long> cell_of(Point2 p) const;
  Point2 centre_of(std::pair<long, long> cell) const;
  const FreeColumn* column(std::pair<long, long> cell) const;
  /// The stylus came down to `level` at the cell's centre without meeting
  /// anything (`stopped`: it met the part there), from clearance height or
  /// from lower down.
  void record(std::pair<long, long> cell, double level, bool stopped, bool from_clearance = true);
  /// Free from clearance down to this level: the stylus came down at least this far from there.
  bool free_at(std::pair<long, long> cell, double level) const;
  std::size_t columns() const noexcept { return columns_.size(); }

private:
  double cell_;
  std::map<std::pair<long, long>, FreeColumn> columns_;
};

}  // namespace lamina::daemon
