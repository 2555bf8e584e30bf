// The connection budgets of the server (see SessionManager in
// server_internal.hpp). A stranger is never refused at accept: it might be
// the operator, whose address may well be the same as the crowd's (loopback,
// a shared NAT). Instead, when strangers fill their budget, the oldest
// stranger of the address holding the most strangers is closed. A stranger
// that trickles its header or idles is old soon; an operator's request comes
// whole within a round trip, is promoted, and leaves the strangers' budget
// for the operators' own.

#include <vector>

#include "protocol/server_internal.hpp"

namespace lamina::protocol::detail {

SessionManager::SessionManager(const ServerOptions& options)
    : max_viewers_(options.max_connections),
      max_operators_(options.max_operator_connections),
      max_strangers_(std::max<std::size_t>(1, options.max_unauthenticated_connections)),
      max_per_address_(std::max<std::size_t>(1, options.max_connections_per_address)) {}

void SessionManager::uncount_locked(const Entry& entry) {
  auto address = addresses_.find(entry.address);
  switch (entry.kind) {
    case Kind::stranger:
      --counts_.strangers;
      strangers_.erase(entry.order);
      if (address != addresses_.end()) --address->second.strangers;
      break;
    case Kind::viewer:
      --counts_.viewers;
      if (address != addresses_.end()) --address->second.viewers;
      break;
    case Kind::operator_:
      --counts_.operators;
      break;
  }
  if (address != addresses_.end() && address->second.strangers == 0 && address->second.viewers == 0)
    addresses_.erase(address);
}

std::shared_ptr<Session> SessionManager::evict_locked(std::unordered_map<Session*, Entry>::iterator it) {
  auto session = it->second.session.lock();
  uncount_locked(it->second);
  sessions_.erase(it);
  return session;
}

std::unordered_map<Session*, SessionManager::Entry>::iterator SessionManager::oldest_stranger_locked(
    const std::string& address) {
  // A stranger just accepted has had no chance to show a token; under a
  // crowd that reconnects as fast as it is closed, taking the oldest alone
  // would close an operator's connection before its first read.
  auto fallback = sessions_.end(), last_resort = sessions_.end();
  for (const auto& [order, raw] : strangers_) {
    auto it = sessions_.find(raw);
    if (it == sessions_.end() || (!address.empty() && it->second.address != address)) continue;
    if (it->second.whole) {
      if (last_resort == sessions_.end()) last_resort = it;
      continue;
    }
    if (it->second.heard) return it;
    if (fallback == sessions_.end()) fallback = it;
  }
  if (fallback == sessions_.end()) return last_resort;
  return fallback;
}

std::size_t SessionManager::admit(const std::shared_ptr<Session>& session, const std::string& address, bool whole) {
  std::vector<std::shared_ptr<Session>> evicted;
  {
    std::lock_guard lock(mutex_);
    // This address at its limit: its own oldest stranger makes room.
    if (auto here = addresses_.find(address);
        here != addresses_.end() && here->second.strangers > 0 &&
        here->second.strangers + here->second.viewers >= max_per_address_) {
      if (auto it = oldest_stranger_locked(address); it != sessions_.end()) evicted.push_back(evict_locked(it));
    }
    // Strangers at their limit: the oldest of the address holding the most.
    while (counts_.strangers >= max_strangers_) {
      const std::string* heaviest = nullptr;
      std::size_t most = 0;
      for (const auto& [where, count] : addresses_)
        if (count.strangers > most) most = count.strangers, heaviest = &where;
      if (!heaviest) break;
      auto it = oldest_stranger_locked(*heaviest);
      if (it == sessions_.end()) break;
      evicted.push_back(evict_locked(it));
    }
    Entry entry{session, address, Kind::stranger, next_order_++, whole, whole};
    strangers_[entry.order] = session.get();
    ++addresses_[address].strangers;
    ++counts_.strangers;
    sessions_[session.get()] = std::move(entry);
  }
  for (auto& closing : evicted)
    if (closing) closing->close();
  return evicted.size();
}

bool SessionManager::promote(Session* session, Role role) {
  std::lock_guard lock(mutex_);
  auto it = sessions_.find(session);
  if (it == sessions_.end()) return false;  // evicted meanwhile
  Entry& entry = it->second;
  const Kind wanted = role == Role::operator_ ? Kind::operator_ : Kind::viewer;
  if (entry.kind == wanted || entry.kind == Kind::operator_) return true;
  if (wanted == Kind::operator_) {
    if (counts_.operators >= max_operators_) return false;
  } else {
    const auto address = addresses_.find(entry.address);
    const std::size_t viewers_here = address == addresses_.end() ? 0 : address->second.viewers;
    if (counts_.viewers >= max_viewers_ || viewers_here >= max_per_address_) return false;
  }
  const std::string where = entry.address;
  uncount_locked(entry);
  entry.kind = wanted;
  if (wanted == Kind::operator_) {
    ++counts_.operators;
  } else {
    ++counts_.viewers;
    ++addresses_[where].viewers;
  }
  return true;
}

std::optional<Role> SessionManager::role_of(Session* session) const {
  std::lock_guard lock(mutex_);
  const auto it = sessions_.find(session);
  if (it == sessions_.end() || it->second.kind == Kind::stranger) return std::nullopt;
  return it->second.kind == Kind::operator_ ? Role::operator_ : Role::viewer;
}

void SessionManager::heard(Session* session) {
  std::lock_guard lock(mutex_);
  if (auto it = sessions_.find(session); it != sessions_.end()) {
    it->second.heard = true;
    it->second.whole = false;
  }
}

void SessionManager::replace(Session* old_session, const std::shared_ptr<Session>& new_session) {
  std::lock_guard lock(mutex_);
  auto it = sessions_.find(old_session);
  if (it == sessions_.end()) return;
  Entry entry = std::move(it->second);
  sessions_.erase(it);
  entry.session = new_session;
  if (entry.kind == Kind::stranger) strangers_[entry.order] = new_session.get();
  sessions_[new_session.get()] = std::move(entry);
}

void SessionManager::remove(Session* session) {
  std::lock_guard lock(mutex_);
  auto it = sessions_.find(session);
  if (it == sessions_.end()) return;  // evicted, or handed over
  uncount_locked(it->second);
  sessions_.erase(it);
}

std::size_t SessionManager::size() const {
  std::lock_guard lock(mutex_);
  return sessions_.size();
}

SessionManager::Counts SessionManager::counts() const {
  std::lock_guard lock(mutex_);
  return counts_;
}

void SessionManager::close_all() {
  std::vector<std::shared_ptr<Session>> open;
  {
    std::lock_guard lock(mutex_);
    for (auto& [raw, entry] : sessions_)
      if (auto session = entry.session.lock()) open.push_back(std::move(session));
  }
  for (auto& session : open) session->close();
}

}  // namespace lamina::protocol::detail
