#pragma once
// One level as GET /api/v1/levels and /api/v1/levels/{i} show it: its z,
// its contours with their place in the level's forest, and the transition
// of the slab to the level above (DESIGN.md section 4.3).

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace lamina::protocol {

struct ContourPayload {
  std::vector<std::array<double, 2>> points;  ///< in-plane mm, closed implicitly, oriented
  int depth = 0;                              ///< in the forest: 0 for an outer wall
  int parent = -1;                            ///< index of the enclosing contour, -1 for a root
  bool hole = false;                          ///< JSON `wall`: "hole" or "outer"
  double area_mm2 = 0;
};

struct TransitionAbove {
  std::vector<std::string> kinds;  ///< as a slab event's `transition`
  bool ambiguous = false;
  double upper_z = 0;
};

struct LevelPayload {
  std::size_t index = 0;
  double z = 0;
  bool refined = false;
  std::uint64_t hits = 0;  ///< the level's accepted hits (a level_done event's `hits`)
  std::vector<ContourPayload> contours;
  std::optional<TransitionAbove> transition_above;  ///< JSON null for the top level
};

void to_json(nlohmann::json& out, const ContourPayload& contour);
void from_json(const nlohmann::json& in, ContourPayload& contour);
void to_json(nlohmann::json& out, const TransitionAbove& transition);
void from_json(const nlohmann::json& in, TransitionAbove& transition);
void to_json(nlohmann::json& out, const LevelPayload& level);
/// Throws nlohmann::json::exception on a missing or mistyped field.
void from_json(const nlohmann::json& in, LevelPayload& level);

}  // namespace lamina::protocol
