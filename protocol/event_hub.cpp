#include "protocol/event_hub.hpp"

#include <algorithm>

namespace lamina::protocol {

EventHub::EventHub(EventHubOptions options) : options_(options) {}

std::uint64_t EventHub::publish(const EventPayload& payload) {
  nlohmann::json fields = payload;
  return publish(type_of(payload), std::move(fields));
}

std::uint64_t EventHub::publish(EventType type, nlohmann::json fields) {
  if (!fields.is_object()) fields = nlohmann::json::object();
  std::lock_guard lock(mutex_);
  const std::uint64_t seq = ++latest_seq_;
  fields["seq"] = seq;
  fields["type"] = to_string(type);
  // Serialized once (outside would race seq order); replaces invalid UTF-8
  // instead of throwing, so a bad device string cannot break the stream.
  auto text = std::make_shared<const std::string>(fields.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
  history_.push_back({seq, text});
  while (history_.size() > options_.history_events) history_.pop_front();
  bool expired = false;
  for (const auto& weak : subscribers_) {
    if (auto subscriber = weak.lock())
      subscriber->deliver(text);
    else
      expired = true;
  }
  if (expired)
    std::erase_if(subscribers_, [](const std::weak_ptr<EventSubscriber>& weak) { return weak.expired(); });
  return seq;
}

std::shared_ptr<const std::string> EventHub::make_resync_locked() const {
  const nlohmann::json event =
      EventPayload(ResyncEvent{latest_seq_, history_.empty() ? std::uint64_t{0} : history_.front().seq});
  return std::make_shared<const std::string>(event.dump());
}

void EventHub::subscribe(const std::shared_ptr<EventSubscriber>& subscriber, std::optional<std::uint64_t> since,
                         std::size_t max_replay) {
  std::lock_guard lock(mutex_);
  if (since) {
    const std::uint64_t wanted_from = *since + 1;
    const std::uint64_t missing = *since <= latest_seq_ ? latest_seq_ - *since : 0;
    const bool from_the_future = *since > latest_seq_;  // e.g. the daemon restarted
    const bool covered = missing == 0 || (!history_.empty() && history_.front().seq <= wanted_from);
    if (from_the_future || !covered || missing > max_replay) {
      subscriber->deliver(make_resync_locked());
    } else {
      for (const auto& stored : history_)
        if (stored.seq >= wanted_from) subscriber->deliver(stored.text);
    }
  }
  std::erase_if(subscribers_, [](const std::weak_ptr<EventSubscriber>& weak) { return weak.expired(); });
  subscribers_.push_back(subscriber);
}

std::uint64_t EventHub::latest_seq() const {
  std::lock_guard lock(mutex_);
  return latest_seq_;
}

std::size_t EventHub::subscriber_count() const {
  std::lock_guard lock(mutex_);
  return static_cast<std::size_t>(std::count_if(subscribers_.begin(), subscribers_.end(),
                                                [](const auto& weak) { return !weak.expired(); }));
}

}  // namespace lamina::protocol
