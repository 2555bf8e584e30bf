#include "reconstruct/mesh_io.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>
#include <vector>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OBJ.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/IO/PLY.h>
#include <CGAL/IO/STL.h>

#include "reconstruct/mesh_check.hpp"

namespace lamina::reconstruct {
namespace {

static_assert(std::endian::native == std::endian::little, "the PLY and STL writers assume a little-endian host");

void append_number(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

void append_number(std::string& out, std::uint64_t value) {
  char buffer[24];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

template <typename T>
void append_binary(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

std::string encode_off(const TriangleMesh& mesh) {
  std::string out = "OFF\n";
  append_number(out, std::uint64_t{mesh.vertices.size()});
  out += ' ';
  append_number(out, std::uint64_t{mesh.triangles.size()});
  out += " 0\n";
  for (const auto& v : mesh.vertices) {
    append_number(out, v.x);
    out += ' ';
    append_number(out, v.y);
    out += ' ';
    append_number(out, v.z);
    out += '\n';
  }
  for (const auto& t : mesh.triangles) {
    out += '3';
    for (std::uint32_t i : t) {
      out += ' ';
      append_number(out, std::uint64_t{i});
    }
    out += '\n';
  }
  return out;
}

std::string encode_obj(const TriangleMesh& mesh) {
  std::string out = "# lamina skin\n";
  for (const auto& v : mesh.vertices) {
    out += "v ";
    append_number(out, v.x);
    out += ' ';
    append_number(out, v.y);
    out += ' ';
    append_number(out, v.z);
    out += '\n';
  }
  for (const auto& t : mesh.triangles) {
    out += 'f';
    for (std::uint32_t i : t) {
      out += ' ';
      append_number(out, std::uint64_t{i} + 1);  // OBJ counts from 1
    }
    out += '\n';
  }
  return out;
}

bool float_exact(const TriangleMesh& mesh) {
  return std::all_of(mesh.vertices.begin(), mesh.vertices.end(),
                     [](const Point3& v) { return on_float_grid(v.x) && on_float_grid(v.y) && on_float_grid(v.z); });
}

std::string encode_ply(const TriangleMesh& mesh) {
  // float32 holds a skin's coordinates exactly (see Skin); any other mesh
  // is written in double, so that the file holds what was checked.
  const bool as_float = float_exact(mesh);
  const char* type = as_float ? "float" : "double";
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment lamina skin, mm\nelement vertex " +
                    std::to_string(mesh.vertices.size()) + "\nproperty " + type + " x\nproperty " + type +
                    " y\nproperty " + type + " z\nelement face " + std::to_string(mesh.triangles.size()) +
                    "\nproperty list uchar int vertex_indices\nend_header\n";
  // The body is sized once and written in place (appending value by value
  // cost a capacity check each).
  const std::size_t header = out.size();
  out.resize(header + (as_float ? 12 : 24) * mesh.vertices.size() + 13 * mesh.triangles.size());
  char* at = out.data() + header;
  const auto put = [&at](auto value) {
    std::memcpy(at, &value, sizeof value);
    at += sizeof value;
  };
  for (const auto& v : mesh.vertices) {
    if (as_float) {
      put(static_cast<float>(v.x));
      put(static_cast<float>(v.y));
      put(static_cast<float>(v.z));
    } else {
      put(v.x);
      put(v.y);
      put(v.z);
    }
  }
  for (const auto& t : mesh.triangles) {
    put(std::uint8_t{3});
    for (std::uint32_t i : t) put(static_cast<std::int32_t>(i));
  }
  return out;
}

std::string encode_stl(const TriangleMesh& mesh) {
  // STL holds float32 only. A mesh off that grid (a level kept in double,
  // see LevelOptions::float_grid) is written only if its rounding keeps
  // what the mesh had: closed, manifold, outward, no self-intersection.
  if (!float_exact(mesh)) {
    const MeshCheck before = check_mesh(mesh);
    TriangleMesh rounded = mesh;
    for (Point3& v : rounded.vertices) v = {to_float_grid(v.x), to_float_grid(v.y), to_float_grid(v.z)};
    const MeshCheck after = check_mesh(rounded);
    const bool kept = (after.closed || !before.closed) && (after.manifold || !before.manifold) &&
                      (after.outward || !before.outward) && after.self_intersections <= before.self_intersections &&
                      after.degenerate_triangles <= before.degenerate_triangles;
    if (!kept)
      throw MeshIoError("mesh: rounded to STL's float32, the mesh would " +
                        std::string(after.self_intersections > before.self_intersections ? "intersect itself"
                                    : !after.closed || !after.manifold             ? "no longer be a closed manifold"
                                    : !after.outward                               ? "no longer face outwards"
                                                                                   : "get degenerate triangles") +
                        " (parts closer than float32 resolution): write a PLY, which keeps double precision");
  }
  std::string out(80, ' ');
  const char title[] = "lamina skin, mm";  // must not start with "solid": readers would take it for ASCII
  std::memcpy(out.data(), title, sizeof title - 1);
  out.reserve(84 + 50 * mesh.triangles.size());
  append_binary(out, static_cast<std::uint32_t>(mesh.triangles.size()));
  for (const auto& t : mesh.triangles) {
    const Point3& a = mesh.vertices[t[0]];
    const Point3& b = mesh.vertices[t[1]];
    const Point3& c = mesh.vertices[t[2]];
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z;
    const double vx = c.x - a.x, vy = c.y - a.y, vz = c.z - a.z;
    double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double length = std::sqrt(nx * nx + ny * ny + nz * nz);
    if (length > 0) nx /= length, ny /= length, nz /= length;
    for (double value : {nx, ny, nz, a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y, c.z})
      append_binary(out, static_cast<float>(value));
    append_binary(out, std::uint16_t{0});
  }
  return out;
}

using CgalPoint = CGAL::Exact_predicates_inexact_constructions_kernel::Point_3;

}  // namespace

std::string_view to_string(MeshFormat format) noexcept {
  switch (format) {
    case MeshFormat::ply: return "ply";
    case MeshFormat::off: return "off";
    case MeshFormat::obj: return "obj";
    case MeshFormat::stl: return "stl";
  }
  return "?";
}

std::optional<MeshFormat> mesh_format_from_name(std::string_view name) noexcept {
  if (name.starts_with('.')) name.remove_prefix(1);
  if (name.size() != 3) return std::nullopt;
  std::string lower(name);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  for (MeshFormat f : {MeshFormat::ply, MeshFormat::off, MeshFormat::obj, MeshFormat::stl})
    if (lower == to_string(f)) return f;
  return std::nullopt;
}

std::optional<MeshFormat> mesh_format_from_path(const std::filesystem::path& path) noexcept {
  const std::string extension = path.extension().string();
  if (extension.empty()) return std::nullopt;
  return mesh_format_from_name(extension);
}

std::string encode_mesh(const TriangleMesh& mesh, MeshFormat format) {
  for (const auto& t : mesh.triangles)
    for (std::uint32_t i : t)
      if (i >= mesh.vertices.size())
        throw MeshIoError("mesh: a triangle refers to vertex " + std::to_string(i) + " of " +
                          std::to_string(mesh.vertices.size()));
  switch (format) {
    case MeshFormat::ply: return encode_ply(mesh);
    case MeshFormat::off: return encode_off(mesh);
    case MeshFormat::obj: return encode_obj(mesh);
    case MeshFormat::stl: return encode_stl(mesh);
  }
  return {};
}

void write_mesh_file(const TriangleMesh& mesh, const std::filesystem::path& path) {
  const auto format = mesh_format_from_path(path);
  if (!format)
    throw MeshIoError(path.string() + ": unknown mesh format '" + path.extension().string() +
                      "' (use .ply, .off, .obj or .stl)");
  std::string bytes;
  try {
    bytes = encode_mesh(mesh, *format);
  } catch (const MeshIoError& e) {
    throw MeshIoError(path.string() + ": " + e.what());
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw MeshIoError(path.string() + ": cannot open for writing: " + std::strerror(errno));
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw MeshIoError(path.string() + ": write failed: " + std::strerror(errno));
}

TriangleMesh read_mesh_file(const std::filesystem::path& path) {
  const auto format = mesh_format_from_path(path);
  if (!format)
    throw MeshIoError(path.string() + ": unknown mesh format '" + path.extension().string() +
                      "' (use .ply, .off, .obj or .stl)");
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error))
    throw MeshIoError(path.string() + ": no such file");
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw MeshIoError(path.string() + ": cannot open: " + std::strerror(errno));
  }
  std::vector<CgalPoint> points;
  std::vector<std::vector<std::size_t>> polygons;
  const std::string name = path.string();
  bool ok = false;
  switch (*format) {
    case MeshFormat::off: ok = CGAL::IO::read_OFF(name, points, polygons); break;
    case MeshFormat::ply: ok = CGAL::IO::read_PLY(name, points, polygons); break;
    case MeshFormat::obj: ok = CGAL::IO::read_OBJ(name, points, polygons); break;
    case MeshFormat::stl: ok = CGAL::IO::read_STL(name, points, polygons); break;
  }
  if (!ok)
    throw MeshIoError(name + ": not a valid " + std::string(to_string(*format)) +
                      " file (bad header, count, number or vertex index)");
  if (polygons.empty()) throw MeshIoError(name + ": no faces");

  TriangleMesh mesh;
  mesh.vertices.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const CgalPoint& p = points[i];
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z()))
      throw MeshIoError(name + ": vertex " + std::to_string(i) + " has a coordinate that is not a finite number");
    mesh.vertices.push_back({p.x(), p.y(), p.z()});
  }
  if (points.size() > std::size_t{UINT32_MAX})
    throw MeshIoError(name + ": more than 2^32 vertices");
  mesh.triangles.reserve(polygons.size());
  for (std::size_t f = 0; f < polygons.size(); ++f) {
    const auto& polygon = polygons[f];
    if (polygon.size() < 3)
      throw MeshIoError(name + ": face " + std::to_string(f) + " has " + std::to_string(polygon.size()) +
                        " corner(s), at least 3 needed");
    for (std::size_t i : polygon)
      if (i >= points.size())
        throw MeshIoError(name + ": face " + std::to_string(f) + " refers to vertex " + std::to_string(i) +
                          " of " + std::to_string(points.size()));
    for (std::size_t k = 1; k + 1 < polygon.size(); ++k)
      mesh.triangles.push_back({static_cast<std::uint32_t>(polygon[0]), static_cast<std::uint32_t>(polygon[k]),
                                static_cast<std::uint32_t>(polygon[k + 1])});
  }
  return mesh;
}

}  // namespace lamina::reconstruct
