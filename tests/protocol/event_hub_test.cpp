#include "protocol/event_hub.hpp"

#include <gtest/gtest.h>

namespace lamina::protocol {
namespace {

struct Recorder : EventSubscriber {
  void deliver(std::shared_ptr<const std::string> event) override { events.push_back(nlohmann::json::parse(*event)); }
  std::vector<nlohmann::json> events;
};

TEST(EventHub, NumbersEventsAndFansThemOut) {
  EventHub hub;
  auto a = std::make_shared<Recorder>();
  auto b = std::make_shared<Recorder>();
  hub.subscribe(a, std::nullopt);
  hub.subscribe(b, std::nullopt);
  EXPECT_EQ(hub.publish(EventType::level_started, {{"level", 0}, {"z", 1.5}}), 1u);
  EXPECT_EQ(hub.publish(EventType::warning, {{"message", "noisy probe"}, {"seq", 99}}), 2u);
  ASSERT_EQ(a->events.size(), 2u);
  EXPECT_EQ(a->events[0]["type"], "level_started");
  EXPECT_EQ(a->events[0]["z"], 1.5);
  EXPECT_EQ(a->events[1]["seq"], 2) << "the hub owns seq";
  EXPECT_EQ(b->events, a->events);
}

TEST(EventHub, ReplaysWhatAReconnectingClientMissed) {
  EventHub hub;
  for (int i = 0; i < 10; ++i) hub.publish(EventType::level_done, {{"level", i}});
  auto late = std::make_shared<Recorder>();
  hub.subscribe(late, 7);
  hub.publish(EventType::state, {{"state", "done"}});
  ASSERT_EQ(late->events.size(), 4u);
  EXPECT_EQ(late->events[0]["seq"], 8);
  EXPECT_EQ(late->events[2]["seq"], 10);
  EXPECT_EQ(late->events[3]["seq"], 11);

  auto up_to_date = std::make_shared<Recorder>();
  hub.subscribe(up_to_date, 11);
  EXPECT_TRUE(up_to_date->events.empty());
}

TEST(EventHub, SendsResyncWhenTheHistoryNoLongerHoldsTheGap) {
  EventHub hub(EventHubOptions{.history_events = 4});
  for (int i = 0; i < 10; ++i) hub.publish(EventType::level_done, {{"level", i}});
  auto client = std::make_shared<Recorder>();
  hub.subscribe(client, 5);  // needs 6..10, history has 7..10
  ASSERT_EQ(client->events.size(), 1u);
  EXPECT_EQ(client->events[0]["type"], "resync");
  EXPECT_EQ(client->events[0]["latest"], 10);
  EXPECT_EQ(client->events[0]["oldest"], 7);

  auto exactly = std::make_shared<Recorder>();
  hub.subscribe(exactly, 6);  // needs 7..10: all there
  ASSERT_EQ(exactly->events.size(), 4u);
  EXPECT_EQ(exactly->events[0]["seq"], 7);

  auto from_the_future = std::make_shared<Recorder>();  // e.g. after a daemon restart
  hub.subscribe(from_the_future, 500);
  ASSERT_EQ(from_the_future->events.size(), 1u);
  EXPECT_EQ(from_the_future->events[0]["type"], "resync");

  auto too_many = std::make_shared<Recorder>();
  hub.subscribe(too_many, 6, /*max_replay=*/2);
  ASSERT_EQ(too_many->events.size(), 1u);
  EXPECT_EQ(too_many->events[0]["type"], "resync");
}

TEST(EventHub, ForgetsSubscribersThatWentAway) {
  EventHub hub;
  auto keep = std::make_shared<Recorder>();
  hub.subscribe(keep, std::nullopt);
  {
    auto gone = std::make_shared<Recorder>();
    hub.subscribe(gone, std::nullopt);
    EXPECT_EQ(hub.subscriber_count(), 2u);
  }
  EXPECT_EQ(hub.subscriber_count(), 1u);
  hub.publish(EventType::fault, {{"reason", "probe disconnected"}});
  EXPECT_EQ(keep->events.size(), 1u);
}

TEST(EventHub, InvalidUtf8InAFieldDoesNotBreakTheStream) {
  EventHub hub;
  auto client = std::make_shared<Recorder>();
  hub.subscribe(client, std::nullopt);
  hub.publish(EventType::warning, {{"message", std::string("garbage \xff\xfe on the line")}});
  ASSERT_EQ(client->events.size(), 1u);
  EXPECT_EQ(client->events[0]["type"], "warning");
}

}  // namespace
}  // namespace lamina::protocol
