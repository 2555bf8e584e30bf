#pragma once
// The events of GET /api/v1/events (DESIGN.md section 4.3) as C++ types,
// each with one to_json/from_json. On the wire every event is one JSON
// object {"seq": N, "type": "<type>", ...its fields}; docs/API.md lists the
// fields and protocol/schema/lamina-api.schema.json checks them.
//
// Level indices count the levels in the skin from the lowest (0), as
// GET /api/v1/levels/{i} does; a refined level inserted below others moves
// them up by one, so clients key levels by z where it matters.

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/status.hpp"

namespace lamina::protocol {

/// The event types of DESIGN.md section 4.3, plus resync (sent by the hub
/// itself when a reconnecting client asks for events it no longer has).
enum class EventType { state, level_started, level_done, slab, mesh, refine, warning, fault, resync };
const char* to_string(EventType type) noexcept;
std::optional<EventType> parse_event_type(std::string_view text) noexcept;

/// The scan changed state.
struct StateEvent {
  ScanState state = ScanState::idle;
  std::string scan_id;
  int levels_planned = 0;
  std::string reason;  ///< why (a fault, an abort); "" when none
};

/// The stylus starts probing a level.
struct LevelStartedEvent {
  std::size_t level = 0;  ///< the index it will have among the levels in the skin
  double z = 0;           ///< mm along the sweep normal
  int levels_planned = 0;
};

/// A level went into the skin.
struct LevelDoneEvent {
  std::size_t level = 0;
  double z = 0;
  std::size_t contours = 0;
  std::uint64_t hits = 0;       ///< this level's own accepted hits
  std::uint64_t scan_hits = 0;  ///< the scan's accepted hits so far (the status `hits`)
  bool refined = false;         ///< inserted by adaptive refinement
  double machine_time_s = 0;    ///< the scan's machine time so far
  std::optional<double> remaining_machine_time_s;  ///< estimated
};

/// The skin between two levels, new or changed by the level just done.
struct SlabEvent {
  std::size_t lower = 0, upper = 0;  ///< level indices
  double lower_z = 0, upper_z = 0;
  std::vector<std::string> transition;  ///< the transition kinds found in the slab ("tube", "branch", ...)
  bool ambiguous = false;
};

/// A new mesh revision.
struct MeshEvent {
  std::uint64_t revision = 0;
  std::size_t triangles = 0;
  std::optional<bool> closed;  ///< set on the finished skin
};

/// Adaptive refinement inserts a level between two.
struct RefineEvent {
  double lower_z = 0, upper_z = 0;
  double z = 0;  ///< the inserted level
  std::string reason;
};

struct WarningEvent {
  std::string message;
};

struct FaultEvent {
  std::string reason;
};

/// The client's ?since=N is no longer in the history: fetch the state again.
struct ResyncEvent {
  std::uint64_t latest = 0;  ///< the newest seq
  std::uint64_t oldest = 0;  ///< the oldest seq still in the history, 0 if none
};

using EventPayload = std::variant<StateEvent, LevelStartedEvent, LevelDoneEvent, SlabEvent, MeshEvent, RefineEvent,
                                  WarningEvent, FaultEvent, ResyncEvent>;
EventType type_of(const EventPayload& payload) noexcept;

/// One event as a client receives it.
struct Event {
  std::uint64_t seq = 0;  ///< 0 on resync (it is not part of the numbered stream)
  EventPayload payload;
};

void to_json(nlohmann::json& out, const StateEvent& e);
void to_json(nlohmann::json& out, const LevelStartedEvent& e);
void to_json(nlohmann::json& out, const LevelDoneEvent& e);
void to_json(nlohmann::json& out, const SlabEvent& e);
void to_json(nlohmann::json& out, const MeshEvent& e);
void to_json(nlohmann::json& out, const RefineEvent& e);
void to_json(nlohmann::json& out, const WarningEvent& e);
void to_json(nlohmann::json& out, const FaultEvent& e);
void to_json(nlohmann::json& out, const ResyncEvent& e);
/// The payload's fields plus "type".
void to_json(nlohmann::json& out, const EventPayload& payload);
/// The payload's fields plus "type" and, unless 0, "seq".
void to_json(nlohmann::json& out, const Event& event);

/// Reads an event as the stream sends it. Unknown extra fields are ignored
/// (a newer daemon may add some); an unknown type or a missing field throws
/// nlohmann::json::exception. A slab's `transition` may also be one string
/// (as protocol-fake-server sent it before the payloads were typed).
void from_json(const nlohmann::json& in, Event& event);

}  // namespace lamina::protocol
