#pragma once
// Mesh files: PLY (binary little endian), OFF, OBJ and STL (binary), picked by
// the file's extension. Writers are ours (fast, no CGAL); readers go through
// CGAL's IO and accept what it accepts (ASCII or binary PLY and STL).

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "reconstruct/mesh.hpp"

namespace lamina::reconstruct {

enum class MeshFormat { ply, off, obj, stl };

/// "ply", "off", "obj", "stl".
std::string_view to_string(MeshFormat format) noexcept;

/// The format named by a file extension or a format name ("ply", ".STL"...); nullopt if unknown.
std::optional<MeshFormat> mesh_format_from_name(std::string_view name) noexcept;

/// The format a path's extension names (case-insensitive); nullopt if unknown.
std::optional<MeshFormat> mesh_format_from_path(const std::filesystem::path& path) noexcept;

/// A mesh file that cannot be read or written; the message names the file and the problem.
class MeshIoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The bytes of a mesh file in the given format (what the HTTP API serves).
/// PLY and STL store coordinates as 32-bit floats, which hold a skin's
/// exactly (see Skin); a mesh with any other coordinate is written as a PLY
/// of doubles, and as an STL only when rounding it keeps it closed,
/// manifold, outward and free of self-intersections (else MeshIoError).
/// OFF and OBJ print doubles in the shortest form that reads back exactly.
std::string encode_mesh(const TriangleMesh& mesh, MeshFormat format);

/// Writes the mesh in the format its extension names. Throws MeshIoError.
void write_mesh_file(const TriangleMesh& mesh, const std::filesystem::path& path);

/// Reads an OFF, PLY, STL or OBJ file (by extension). Polygons with more than
/// three corners are split into fans. Throws MeshIoError when the file is
/// missing, malformed, or refers to vertices it does not have.
TriangleMesh read_mesh_file(const std::filesystem::path& path);

}  // namespace lamina::reconstruct
