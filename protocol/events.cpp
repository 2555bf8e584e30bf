#include "protocol/events.hpp"

#include <array>

namespace lamina::protocol {

using nlohmann::json;

namespace {

constexpr std::array<const char*, 9> k_type_names = {"state", "level_started", "level_done", "slab",  "mesh",
                                                     "refine", "warning",      "fault",      "resync"};

template <class T>
std::optional<T> optional_field(const json& in, const char* key) {
  if (!in.contains(key) || in.at(key).is_null()) return std::nullopt;
  return in.at(key).get<T>();
}

}  // namespace

const char* to_string(EventType type) noexcept { return k_type_names[static_cast<std::size_t>(type)]; }

std::optional<EventType> parse_event_type(std::string_view text) noexcept {
  for (std::size_t i = 0; i < k_type_names.size(); ++i)
    if (text == k_type_names[i]) return static_cast<EventType>(i);
  return std::nullopt;
}

EventType type_of(const EventPayload& payload) noexcept {
  // The variant's alternatives are in EventType's order.
  return static_cast<EventType>(payload.index());
}

void to_json(json& out, const StateEvent& e) {
  out = json{{"state", to_string(e.state)}, {"scan_id", e.scan_id}, {"levels_planned", e.levels_planned}};
  if (!e.reason.empty()) out["reason"] = e.reason;
}

void to_json(json& out, const LevelStartedEvent& e) {
  out = json{{"level", e.level}, {"z", e.z}, {"levels_planned", e.levels_planned}};
}

void to_json(json& out, const LevelDoneEvent& e) {
  out = json{{"level", e.level},         {"z", e.z},
             {"contours", e.contours},   {"hits", e.hits},
             {"scan_hits", e.scan_hits}, {"refined", e.refined},
             {"machine_time_s", e.machine_time_s}};
  if (e.remaining_machine_time_s) out["remaining_machine_time_s"] = *e.remaining_machine_time_s;
}

void to_json(json& out, const SlabEvent& e) {
  out = json{{"lower", e.lower},           {"upper", e.upper},           {"lower_z", e.lower_z},
             {"upper_z", e.upper_z},       {"transition", e.transition}, {"ambiguous", e.ambiguous}};
}

void to_json(json& out, const MeshEvent& e) {
  out = json{{"revision", e.revision}, {"triangles", e.triangles}};
  if (e.closed) out["closed"] = *e.closed;
}

void to_json(json& out, const RefineEvent& e) {
  out = json{{"lower_z", e.lower_z}, {"upper_z", e.upper_z}, {"z", e.z}, {"reason", e.reason}};
}

void to_json(json& out, const WarningEvent& e) { out = json{{"message", e.message}}; }
void to_json(json& out, const FaultEvent& e) { out = json{{"reason", e.reason}}; }
void to_json(json& out, const ResyncEvent& e) { out = json{{"latest", e.latest}, {"oldest", e.oldest}}; }

void to_json(json& out, const EventPayload& payload) {
  std::visit([&out](const auto& e) { to_json(out, e); }, payload);
  out["type"] = to_string(type_of(payload));
}

void to_json(json& out, const Event& event) {
  to_json(out, event.payload);
  if (event.seq != 0) out["seq"] = event.seq;
}

void from_json(const json& in, Event& event) {
  const std::string type_name = in.at("type").get<std::string>();
  const auto type = parse_event_type(type_name);
  if (!type) throw json::other_error::create(501, "unknown event type \"" + type_name + "\"", &in);
  Event out;
  out.seq = in.value("seq", std::uint64_t{0});
  switch (*type) {
    case EventType::state: {
      StateEvent e;
      const auto state = parse_scan_state(in.at("state").get<std::string>());
      if (!state) throw json::other_error::create(501, "unknown state " + in.at("state").dump(), &in);
      e.state = *state;
      e.scan_id = in.value("scan_id", std::string());
      e.levels_planned = in.value("levels_planned", 0);
      e.reason = in.value("reason", std::string());
      out.payload = e;
      break;
    }
    case EventType::level_started:
      out.payload = LevelStartedEvent{in.at("level").get<std::size_t>(), in.at("z").get<double>(),
                                      in.value("levels_planned", 0)};
      break;
    case EventType::level_done: {
      LevelDoneEvent e;
      in.at("level").get_to(e.level);
      in.at("z").get_to(e.z);
      in.at("contours").get_to(e.contours);
      in.at("hits").get_to(e.hits);
      e.scan_hits = in.value("scan_hits", std::uint64_t{0});
      e.refined = in.value("refined", false);
      e.machine_time_s = in.value("machine_time_s", 0.0);
      e.remaining_machine_time_s = optional_field<double>(in, "remaining_machine_time_s");
      out.payload = e;
      break;
    }
    case EventType::slab: {
      SlabEvent e;
      in.at("lower").get_to(e.lower);
      in.at("upper").get_to(e.upper);
      e.lower_z = in.value("lower_z", 0.0);
      e.upper_z = in.value("upper_z", 0.0);
      const json& transition = in.at("transition");
      if (transition.is_string()) e.transition = {transition.get<std::string>()};
      else transition.get_to(e.transition);
      e.ambiguous = in.value("ambiguous", false);
      out.payload = e;
      break;
    }
    case EventType::mesh:
      out.payload = MeshEvent{in.at("revision").get<std::uint64_t>(), in.value("triangles", std::size_t{0}),
                              optional_field<bool>(in, "closed")};
      break;
    case EventType::refine:
      out.payload = RefineEvent{in.at("lower_z").get<double>(), in.at("upper_z").get<double>(),
                                in.at("z").get<double>(), in.value("reason", std::string())};
      break;
    case EventType::warning: out.payload = WarningEvent{in.at("message").get<std::string>()}; break;
    case EventType::fault: out.payload = FaultEvent{in.at("reason").get<std::string>()}; break;
    case EventType::resync:
      out.payload = ResyncEvent{in.at("latest").get<std::uint64_t>(), in.value("oldest", std::uint64_t{0})};
      break;
  }
  event = std::move(out);
}

}  // namespace lamina::protocol
