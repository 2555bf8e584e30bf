// The typed payloads of protocol/ (events, status, plan, level): each JSON
// form reads back into the value it was written from, a client reading the
// stream refuses what it cannot trust, and the shapes the schema fixes
// (slab.transition an array, level_done.hits the level's own) hold.
#include "protocol/events.hpp"

#include <gtest/gtest.h>

#include "protocol/level.hpp"
#include "protocol/plan.hpp"
#include "protocol/status.hpp"

namespace lamina::protocol {
namespace {

using nlohmann::json;

Event round_trip(const Event& event) { return json(event).get<Event>(); }

TEST(Events, EveryTypeReadsBackWhatWasWritten) {
  const std::vector<EventPayload> payloads = {
      StateEvent{ScanState::paused, "scan-7", 12, "operator"},
      LevelStartedEvent{3, 7.5, 12},
      LevelDoneEvent{3, 7.5, 2, 41, 160, true, 83.25, 120.5},
      SlabEvent{2, 3, 5.5, 7.5, {"tube", "birth"}, true},
      MeshEvent{9, 1200, true},
      RefineEvent{5.5, 7.5, 6.5, "ambiguous slab"},
      WarningEvent{"a contour did not close"},
      FaultEvent{"ALARM:1 hard limit"},
      ResyncEvent{140, 40},
  };
  std::uint64_t seq = 1;
  for (const auto& payload : payloads) {
    const Event event{seq++, payload};
    const json wire = event;
    EXPECT_EQ(wire.at("type"), to_string(type_of(payload)));
    EXPECT_EQ(wire.at("seq"), event.seq);
    const Event back = round_trip(event);
    EXPECT_EQ(back.seq, event.seq);
    EXPECT_EQ(json(back), wire) << wire.dump();
  }
}

TEST(Events, ASlabCarriesItsTransitionKindsAsAnArray) {
  const json wire = Event{4, SlabEvent{0, 1, 1, 3, {"branch"}, false}};
  ASSERT_TRUE(wire.at("transition").is_array()) << "laminactl watch crashed on this shape once (issue 18)";
  EXPECT_EQ(wire.at("transition"), json::array({"branch"}));
  // One string (what protocol-fake-server once sent) still reads as one kind.
  json old = wire;
  old["transition"] = "tube";
  EXPECT_EQ(std::get<SlabEvent>(old.get<Event>().payload).transition, std::vector<std::string>{"tube"});
}

TEST(Events, LevelDoneKeepsTheLevelsOwnHitsApartFromTheRunningTotal) {
  const json wire = Event{5, LevelDoneEvent{1, 3, 1, 30, 75, false, 10, std::nullopt}};
  EXPECT_EQ(wire.at("hits"), 30);
  EXPECT_EQ(wire.at("scan_hits"), 75);
  EXPECT_FALSE(wire.contains("remaining_machine_time_s")) << "no estimate: the field is left out, not 0";
  const auto back = std::get<LevelDoneEvent>(wire.get<Event>().payload);
  EXPECT_EQ(back.hits, 30u);
  EXPECT_EQ(back.scan_hits, 75u);
  EXPECT_FALSE(back.remaining_machine_time_s);
}

TEST(Events, AnUnknownTypeOrAMissingFieldThrowsAndExtraFieldsAreIgnored) {
  EXPECT_THROW((json{{"type", "levle_done"}, {"seq", 1}}.get<Event>()), json::exception);
  EXPECT_THROW((json{{"type", "level_done"}, {"seq", 1}, {"level", 0}, {"z", 1.0}}.get<Event>()), json::exception);
  EXPECT_THROW((json{{"type", "state"}, {"seq", 1}, {"state", "sleeping"}}.get<Event>()), json::exception);
  EXPECT_THROW((json{{"type", "slab"}, {"lower", 0}, {"upper", 1}, {"transition", 3}}.get<Event>()), json::exception);
  const Event fine = json{{"type", "warning"}, {"seq", 2}, {"message", "m"}, {"added_later", 1}}.get<Event>();
  EXPECT_EQ(std::get<WarningEvent>(fine.payload).message, "m");
  // A resync is not part of the numbered stream: no seq on the wire.
  EXPECT_FALSE(json(Event{0, ResyncEvent{3, 1}}).contains("seq"));
}

ScanPlan sample_plan() {
  ScanPlan plan;
  plan.normal = {0, 0, 1};
  plan.z_min = 3;
  plan.z_max = 75;
  plan.levels = 6;
  plan.strategy = "radial";
  plan.point_spacing = 3;
  plan.region_min = {100, 110};
  plan.region_max = {200, 190};
  plan.adaptive = false;
  plan.max_refine_depth = 2;
  return plan;
}

TEST(Plan, OnlyTheSetOneOfSpacingAndLevelsIsWrittenAndItReadsBack) {
  ScanPlan plan = sample_plan();
  json wire = plan;
  EXPECT_EQ(wire.at("levels"), 6);
  EXPECT_FALSE(wire.contains("spacing"));
  EXPECT_EQ(json(wire.get<ScanPlan>()), wire);
  plan.levels.reset();
  plan.spacing = 8;
  wire = plan;
  EXPECT_FALSE(wire.contains("levels"));
  EXPECT_EQ(wire.at("spacing"), 8.0);
  EXPECT_EQ(json(wire.get<ScanPlan>()), wire);
  wire.erase("z_max");
  EXPECT_THROW(wire.get<ScanPlan>(), json::exception);
}

TEST(Status, ReadsBackWithThePlanDeviceAndStylusAndKeepsUnknownFields) {
  StatusSnapshot status;
  status.state = ScanState::scanning;
  status.scan_id = "scan-2";
  status.levels_done = 2;
  status.levels_planned = 10;
  status.hits = 88;
  status.current_level_z_mm = 19.0;
  status.device_state = "probing";
  status.device = {"table", "grbl", "/dev/ttyUSB0", "grbl 1.1h"};
  status.device_position = std::array<double, 3>{150, 120.5, 19};
  status.mesh_revision = 2;
  status.warnings = {"w"};
  status.machine_time_s = 42;
  status.remaining_machine_time_s = 170;
  status.plan = sample_plan();
  status.extra = json{{"report", {{"genus", 0}}}, {"state", "ignored: the typed field wins"}};
  const json wire = status;
  EXPECT_EQ(wire.at("state"), "scanning");
  EXPECT_EQ(wire.at("device").at("endpoint"), "/dev/ttyUSB0");
  EXPECT_EQ(wire.at("plan").at("levels"), 6);
  EXPECT_EQ(wire.at("report").at("genus"), 0);
  const StatusSnapshot back = wire.get<StatusSnapshot>();
  EXPECT_EQ(json(back), wire);
  EXPECT_EQ(back.device.kind, "table");
  ASSERT_TRUE(back.device_position);
  EXPECT_DOUBLE_EQ((*back.device_position)[1], 120.5);
  ASSERT_TRUE(back.plan);
  EXPECT_EQ(back.plan->strategy, "radial");

  StatusSnapshot idle;
  const json idle_wire = idle;
  EXPECT_TRUE(idle_wire.at("current_level_z").is_null());
  EXPECT_FALSE(idle_wire.contains("plan")) << "no scan started: no plan in force";
  EXPECT_THROW((json{{"state", "idle"}}.get<StatusSnapshot>()), json::exception);
}

TEST(Level, ReadsBackWithItsForestAndTheTransitionAbove) {
  LevelPayload level;
  level.index = 1;
  level.z = 3;
  level.hits = 40;
  level.contours = {{{{0, 0}, {10, 0}, {10, 10}}, 0, -1, false, 50},
                    {{{2, 2}, {4, 2}, {4, 4}}, 1, 0, true, 2}};
  level.transition_above = TransitionAbove{{"tube", "hole-death"}, false, 5};
  const json wire = level;
  EXPECT_EQ(wire.at("contours").at(1).at("wall"), "hole");
  EXPECT_EQ(json(wire.get<LevelPayload>()), wire);
  level.transition_above.reset();
  EXPECT_TRUE(json(level).at("transition_above").is_null()) << "the top level has none";
}

}  // namespace
}  // namespace lamina::protocol
