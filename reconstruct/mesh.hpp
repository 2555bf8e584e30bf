#pragma once
// A triangle mesh as plain values: what the skin is published as, what the
// writers write and the checks check. Triangles are counter-clockwise seen
// from outside (outward normals).

#include <array>
#include <cstdint>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

struct TriangleMesh {
  std::vector<Point3> vertices;                        ///< mm
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< indices into vertices, outward CCW
};

}  // namespace lamina::reconstruct
