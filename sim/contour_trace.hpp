#pragma once
// What an analog scanning probe does on an unknown contour (I++ DME's
// ScanInPlaneEndIsSphere): the ball, touching the part, follows it in a
// plane, keeping contact, until it enters a stop sphere for the n-th time.
//
// The ball centre moves on the part's offset surface (the points at ball
// radius from it) cut by the plane: the exact locus a real probe's centre
// follows, on sloped walls too (where the contact is off the plane). It is
// sampled a chord apart (step_mm, at most 1.8 ball radii): from each sample
// the next is where the circle of that radius around it, swept from the
// outward normal forward and on into the material, first meets the locus
// (the ball-overlap test of probe physics brackets it, the distance to the
// part pins it to 1e-9 mm), so convex corners, concave corners and slots
// are followed without shortcuts through material. Features smaller than
// the chord can be stepped over, as a real probe scanning at that density
// would miss them.

#include <string>
#include <vector>

#include "drivers/device.hpp"
#include "drivers/envelope.hpp"

namespace lamina::sim {

using drivers::Vec3;
class Part;

struct ContourTraceRequest {
  Vec3 start;                   ///< ball centre at the start, touching the part
  Vec3 plane_normal;            ///< the ball centre stays in the plane through `start` with this normal
  Vec3 direction_point;         ///< the trace leaves `start` toward this point
  double step_mm = 0.5;         ///< chord between samples
  double radius_mm = 1.0;       ///< ball radius
  Vec3 stop_centre;             ///< the stop sphere
  double stop_diameter_mm = 0;
  int stop_entry = 1;           ///< stop at the n-th entry into the sphere, where the centre is nearest it
  double max_length_mm = 20000; ///< give up beyond this path length
  drivers::Envelope envelope{{-1e9, -1e9, -1e9}, {1e9, 1e9, 1e9}};
};

struct TracedPoint {
  Vec3 centre;  ///< ball centre
  Vec3 normal;  ///< unit surface normal at the contact (from the surface to the centre)
};

struct ContourTrace {
  std::vector<TracedPoint> points;  ///< reported, step_mm apart, from the start (included) to where it stopped
  std::vector<TracedPoint> path;    ///< every sample the ball went through (points are among them)
  bool stopped = false;             ///< reached the stop sphere's n-th entry
  std::string failure;              ///< why it ended otherwise (empty when stopped)
  bool left_envelope = false;       ///< it ended because the next point lay outside the envelope
  double length_mm = 0;             ///< path length along the samples
};

ContourTrace trace_contour(const Part& part, const ContourTraceRequest& request);

/// Machine time of following `points` at `speed_mm_per_s`, slowing where the
/// path bends so that the centripetal acceleration stays within
/// `acceleration_mm_per_s2`, starting and ending at rest.
double trace_time_s(const std::vector<TracedPoint>& points, double speed_mm_per_s, double acceleration_mm_per_s2);

}  // namespace lamina::sim
