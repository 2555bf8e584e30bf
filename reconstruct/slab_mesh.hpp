#pragma once
// Triangles of one slab (or one cap), stored apart so that adding a level
// never touches the rest of the skin. A vertex reference names the lower
// level's vertices, the upper level's, or the slab's own (mid-slab shelf
// vertices); the skin resolves them when it assembles the mesh.

#include <array>
#include <cstdint>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

using VertexRef = std::uint32_t;
inline constexpr VertexRef k_lower_vertex = 0u << 30;  ///< index into the lower level's vertices
inline constexpr VertexRef k_upper_vertex = 1u << 30;  ///< index into the upper level's vertices
inline constexpr VertexRef k_own_vertex = 2u << 30;    ///< index into SlabMesh::vertices
inline constexpr VertexRef k_index_mask = (1u << 30) - 1;
inline constexpr VertexRef tag_of(VertexRef r) noexcept { return r & ~k_index_mask; }
inline constexpr std::uint32_t index_of(VertexRef r) noexcept { return r & k_index_mask; }

struct SlabMesh {
  std::vector<Point3> vertices;                     ///< the slab's own vertices, mm
  std::vector<std::array<VertexRef, 3>> triangles;  ///< outward CCW
};

}  // namespace lamina::reconstruct
