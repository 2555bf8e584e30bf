#pragma once
// What `--object` names: a mesh file or a built-in primitive such as
// "sphere:25" or "torus:30,10" (DESIGN.md section 4.1).

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace lamina::sim {

struct PartSpec {
  enum class Kind { mesh_file, primitive };
  Kind kind = Kind::mesh_file;
  std::string name;                 ///< file path, or primitive name ("sphere")
  std::vector<double> parameters;   ///< primitive parameters, mm
};

/// Thrown for a malformed --object value; the message names the problem.
struct PartSpecError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// "sphere:25" -> primitive sphere (25); anything without a known
/// "<primitive>:" prefix is a mesh file path.
PartSpec parse_part_spec(std::string_view text);

}  // namespace lamina::sim
