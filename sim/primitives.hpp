#pragma once
// Built-in parts (`--object sphere:25`, DESIGN.md section 4.1), triangulated.
// The simulator's truth is the triangle mesh, not the analytic shape: the
// tessellation is chosen fine enough that probing reads as the named shape to
// about k_primitive_tolerance_mm, far below a scan's 0.01 mm. Every primitive
// sits with its bounding-box bottom centre at the origin (z up), as --place
// expects.

#include "sim/part_spec.hpp"
#include "sim/probe_physics.hpp"

namespace lamina::sim {

/// Largest distance between a curved primitive's mesh and its analytic surface, mm.
inline constexpr double k_primitive_tolerance_mm = 0.002;

/// Sphere of radius R, centre (0, 0, R): a subdivided icosahedron, vertices on the sphere.
TriangleMesh make_sphere(double radius_mm, double tolerance_mm = k_primitive_tolerance_mm);
/// Axis-aligned box X by Y by Z, 12 triangles.
TriangleMesh make_box(double x_mm, double y_mm, double z_mm);
/// Cylinder of radius R and height H standing on z = 0, axis z.
TriangleMesh make_cylinder(double radius_mm, double height_mm, double tolerance_mm = k_primitive_tolerance_mm);
/// Torus lying flat (axis z): major radius R (centre of the tube), minor radius r.
TriangleMesh make_torus(double major_mm, double minor_mm, double tolerance_mm = k_primitive_tolerance_mm);
/// Genus 2: two lying tori (R, r) side by side along x, fused where they
/// overlap (their centres 2R + r apart), by CGAL corefinement.
TriangleMesh make_double_torus(double major_mm, double minor_mm, double tolerance_mm = 4 * k_primitive_tolerance_mm);

/// The mesh of a primitive spec (spec.kind == primitive); throws PartSpecError
/// for an unknown primitive or impossible parameters (a torus with r >= R).
TriangleMesh make_primitive(const PartSpec& spec);

/// Number of segments around a circle of radius r so that chords stay within
/// `tolerance` of the arc (at least 16, a multiple of 4, at most 4096).
unsigned circle_segments(double radius_mm, double tolerance_mm);

}  // namespace lamina::sim
