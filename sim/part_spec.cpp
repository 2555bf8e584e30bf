#include "sim/part_spec.hpp"

#include <array>
#include <charconv>
#include <cmath>

namespace lamina::sim {

namespace {

struct PrimitiveArity {
  std::string_view name;
  std::size_t parameters;
  std::string_view meaning;
};

constexpr std::array<PrimitiveArity, 5> k_primitives{{
    {"sphere", 1, "R"},
    {"box", 3, "X,Y,Z"},
    {"cylinder", 2, "R,H"},
    {"torus", 2, "R,r"},
    {"double-torus", 2, "R,r"},
}};

double parse_number(std::string_view text, std::string_view whole) {
  double value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc{} || end != text.data() + text.size() || !std::isfinite(value) || value <= 0)
    throw PartSpecError("--object '" + std::string(whole) + "': '" + std::string(text) +
                        "' is not a positive number of mm");
  return value;
}

}  // namespace

PartSpec parse_part_spec(std::string_view text) {
  const auto colon = text.find(':');
  if (colon != std::string_view::npos) {
    const std::string_view head = text.substr(0, colon);
    for (const auto& primitive : k_primitives) {
      if (head != primitive.name) continue;
      PartSpec spec{PartSpec::Kind::primitive, std::string(head), {}};
      std::string_view rest = text.substr(colon + 1);
      while (true) {
        const auto comma = rest.find(',');
        spec.parameters.push_back(parse_number(rest.substr(0, comma), text));
        if (comma == std::string_view::npos) break;
        rest = rest.substr(comma + 1);
      }
      if (spec.parameters.size() != primitive.parameters)
        throw PartSpecError("--object '" + std::string(text) + "': " + std::string(primitive.name) + " takes " +
                            std::string(primitive.meaning));
      return spec;
    }
  }
  if (text.empty()) throw PartSpecError("--object is empty: give a mesh file or a primitive such as sphere:25");
  return PartSpec{PartSpec::Kind::mesh_file, std::string(text), {}};
}

}  // namespace lamina::sim
