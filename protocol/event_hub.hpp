#pragma once
// EventHub: the daemon publishes scan events, WebSocket sessions subscribe.
//
//   scan thread ──publish()──► EventHub ──deliver()──► each subscriber's bounded queue
//                                  │                         (never blocks; a full
//                               history (bounded)             queue drops the client)
//                                  └── subscribe(since=N) replays N+1.. or sends resync
//
// Every event is one JSON object {"seq": N, "type": "...", ...fields} (the
// payload types of protocol/events.hpp), serialized once and shared by all
// subscribers. publish() costs one serialization plus,
// per subscriber, a lock and a push; it never waits for a network write.

#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/events.hpp"

namespace lamina::protocol {

/// Receives serialized events. deliver() is called with the hub's lock held:
/// it must not block nor call back into the hub.
class EventSubscriber {
 public:
  virtual ~EventSubscriber() = default;
  virtual void deliver(std::shared_ptr<const std::string> event) = 0;
};

struct EventHubOptions {
  std::size_t history_events = 4096;  ///< events kept for ?since=N replay
};

class EventHub {
 public:
  explicit EventHub(EventHubOptions options = {});

  /// Assigns the next sequence number (from 1), stores, and fans out.
  std::uint64_t publish(const EventPayload& payload);
  /// The same with raw fields, for tests of the stream itself: `fields` must
  /// be a JSON object (or null); its "seq" and "type" keys are overwritten.
  /// The daemon and the fake service publish payloads.
  std::uint64_t publish(EventType type, nlohmann::json fields = nlohmann::json::object());

  /// Registers `subscriber` (held weakly: it unsubscribes by dying). With
  /// `since`, first delivers every event after `since` if the history still
  /// holds them all and there are at most `max_replay` of them, else one
  /// resync event. Replay and registration are atomic with publish().
  void subscribe(const std::shared_ptr<EventSubscriber>& subscriber, std::optional<std::uint64_t> since,
                 std::size_t max_replay = SIZE_MAX);

  std::uint64_t latest_seq() const;
  /// Live subscribers (expired ones are pruned on the next publish).
  std::size_t subscriber_count() const;

 private:
  struct Stored {
    std::uint64_t seq;
    std::shared_ptr<const std::string> text;
  };
  std::shared_ptr<const std::string> make_resync_locked() const;

  const EventHubOptions options_;
  mutable std::mutex mutex_;
  std::uint64_t latest_seq_ = 0;
  std::deque<Stored> history_;
  std::vector<std::weak_ptr<EventSubscriber>> subscribers_;
};

}  // namespace lamina::protocol
