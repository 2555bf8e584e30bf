#include "protocol/level.hpp"

namespace lamina::protocol {

using nlohmann::json;

void to_json(json& out, const ContourPayload& contour) {
  out = json{{"points", contour.points},
             {"depth", contour.depth},
             {"parent", contour.parent},
             {"wall", contour.hole ? "hole" : "outer"},
             {"area_mm2", contour.area_mm2}};
}

void from_json(const json& in, ContourPayload& contour) {
  in.at("points").get_to(contour.points);
  in.at("depth").get_to(contour.depth);
  in.at("parent").get_to(contour.parent);
  contour.hole = in.at("wall").get<std::string>() == "hole";
  contour.area_mm2 = in.value("area_mm2", 0.0);
}

void to_json(json& out, const TransitionAbove& transition) {
  out = json{{"kinds", transition.kinds}, {"ambiguous", transition.ambiguous}, {"upper_z", transition.upper_z}};
}

void from_json(const json& in, TransitionAbove& transition) {
  in.at("kinds").get_to(transition.kinds);
  in.at("ambiguous").get_to(transition.ambiguous);
  in.at("upper_z").get_to(transition.upper_z);
}

void to_json(json& out, const LevelPayload& level) {
  out = json{{"index", level.index},
             {"z", level.z},
             {"refined", level.refined},
             {"hits", level.hits},
             {"contours", level.contours},
             {"transition_above", nullptr}};
  if (level.transition_above) out["transition_above"] = *level.transition_above;
}

void from_json(const json& in, LevelPayload& level) {
  LevelPayload l;
  in.at("index").get_to(l.index);
  in.at("z").get_to(l.z);
  l.refined = in.value("refined", false);
  l.hits = in.value("hits", std::uint64_t{0});
  in.at("contours").get_to(l.contours);
  if (in.contains("transition_above") && !in.at("transition_above").is_null())
    l.transition_above = in.at("transition_above").get<TransitionAbove>();
  level = std::move(l);
}

}  // namespace lamina::protocol
