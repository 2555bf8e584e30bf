#pragma once
// Level assembly: the hits of one level (stylus ball centres) become ordered
// closed contours in the level plane (step 5 of "from a touch to a mesh
// revision" in docs/ARCHITECTURE.md). Works on hits in probing order (contour-follow) and on
// unordered hits (an arm trace, a radial sweep):
//
//   project onto the plane ─► merge duplicates ─► chain nearest neighbours
//   (a step longer than gap_factor * point_spacing ends a chain) ─► join the
//   chains end to end, or close them ─► merge a contour followed twice into
//   one ─► fold stragglers back in ─► drop
//   isolated hits and spikes ─► contours
//
// The contours are still ball-centre paths: stylus_compensation.hpp turns
// them into the surface.

#include <cstddef>
#include <string>
#include <vector>

#include "daemon/plane_frame.hpp"
#include "reconstruct/contour_set.hpp"

namespace lamina::daemon {

struct AssemblyOptions {
  double point_spacing = 2.0;     ///< mm, the planned distance between hits
  double gap_factor = 3.0;        ///< a step longer than gap_factor * point_spacing is a gap
  double outlier_distance = 0;    ///< mm off the line of its neighbours = spike; 0: 1.5 * point_spacing
  std::size_t min_points = 3;     ///< fewer hits do not make a contour
  bool ordered = false;           ///< hits come in probing order along each contour
};

/// One hit as the assembler sees it.
struct LevelHit {
  Vec3 position;                  ///< ball centre, machine mm
  Vec3 direction;                 ///< direction of the probe move (toward the material); zero if unknown
};

/// One assembled contour with, per point, the in-plane direction toward the
/// material when the hit carried one (zero otherwise).
struct AssembledContour {
  std::vector<reconstruct::Point2> points;
  std::vector<reconstruct::Point2> toward_material;
  double largest_gap = 0;         ///< longest edge, mm (the closing edge included)
};

struct AssembledLevel {
  double z = 0;
  std::vector<AssembledContour> contours;
  std::size_t hits = 0;           ///< input hits
  std::size_t duplicates = 0;     ///< merged (closer than 1% of point spacing, or than a quarter spacing to the previous hit of their contour)
  std::size_t outliers = 0;       ///< isolated hits, spikes and fragments too short to be a contour
  std::size_t gaps = 0;           ///< contours closed across a gap longer than the threshold
  std::size_t retraced = 0;       ///< contours followed a second time, merged into the first trace's
  std::vector<std::string> warnings;

  /// The contours as reconstruct takes them.
  reconstruct::RawLevel raw() const;
};

/// Assembles the hits of the level at coordinate `z` along frame.n.
AssembledLevel assemble_level(const std::vector<LevelHit>& hits, double z, const PlaneFrame& frame,
                              const AssemblyOptions& options);

}  // namespace lamina::daemon
