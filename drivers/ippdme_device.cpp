// <utility> first: Boost 1.74's awaitable.hpp uses std::exchange without including it.
#include <utility>

// GCC 12 warns that Asio's coroutine frames (allocated by their own
// operator new, recycled per thread) are freed by a mismatched operator
// delete: a false positive of -Wmismatched-new-delete on coroutine frames
// whose promise types define both.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

#include "drivers/ippdme_device.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <vector>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/connect.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/asio/write.hpp>

#include "drivers/errors.hpp"
#include "drivers/ippdme_parser.hpp"
#include "drivers/logger.hpp"

namespace lamina::drivers {

namespace asio = boost::asio;
using asio::ip::tcp;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;
template <class T>
using Task = asio::awaitable<T>;

namespace {

Vec3 add(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 sub(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 mul(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double norm(Vec3 a) { return std::sqrt(dot(a, a)); }

std::string point_text(const Vec3& p) {
  char b[128];
  std::snprintf(b, sizeof b, "(%.4f, %.4f, %.4f)", p.x, p.y, p.z);
  return b;
}

std::string xyz(const Vec3& p) {
  return "X(" + ippdme::format_number(p.x) + "),Y(" + ippdme::format_number(p.y) + "),Z(" +
         ippdme::format_number(p.z) + ")";
}

std::string ijk(const Vec3& n) {
  return "IJK(" + ippdme::format_number(n.x) + "," + ippdme::format_number(n.y) + "," + ippdme::format_number(n.z) + ")";
}

/// "PtMeas: error 1006 (severity 2, Surface not found): \"...\"".
std::string describe(const ippdme::ErrorReport& e) {
  char number[16];
  std::snprintf(number, sizeof number, "%04d", e.code);
  const char* meaning = ippdme::error_meaning(e.code);
  std::string text = (e.method.empty() ? std::string() : e.method + ": ") + "I++ error " + number + " (severity " +
                     std::to_string(e.severity) + (meaning ? std::string(", ") + meaning : std::string()) + ")";
  if (!e.text.empty()) text += ": \"" + e.text + "\"";
  return text;
}

/// The Device error an I++ error stands for.
DeviceError kind_of(const ippdme::ErrorReport& e) {
  switch (e.code) {
    case 1001: case 2504: return DeviceError::probe_in_contact;
    case 1008: return DeviceError::outside_envelope;
    case 501: case 502: case 508: case 509: case 1010: case 1502: return DeviceError::rejected;
    default: return DeviceError::alarm;
  }
}

/// The name of a command, for messages: "PtMeas(X(1)...)" -> "PtMeas".
std::string method_of(const std::string& command) { return command.substr(0, command.find('(')); }

}  // namespace

struct IppdmeDevice::Impl : std::enable_shared_from_this<Impl> {
  Impl(asio::any_io_executor executor, IppdmeOptions options_in, std::shared_ptr<spdlog::logger> log_in)
      : strand(asio::make_strand(executor)),
        options(std::move(options_in)),
        log(logger_or_quiet(std::move(log_in))),
        socket(strand),
        gate(strand) {}

  /// One command in flight, from its write to its `%` (or error).
  struct Pending {
    explicit Pending(const asio::strand<asio::any_io_executor>& s) : wake(s) {}
    ippdme::Tag tag;
    std::string command;
    std::vector<std::string> data;              ///< '#' lines
    std::vector<ippdme::ErrorReport> notes;     ///< severity 0 and 1
    std::optional<ippdme::ErrorReport> error;   ///< severity >= 2: the transaction failed
    std::optional<Error> failure;               ///< the link, garbage, a timeout, another's error
    bool acked = false, done = false;
    asio::steady_timer wake;                    ///< cancelled when something arrives for it
    bool finished() const { return done || error || failure; }
  };

  /// What a transaction gave.
  struct Outcome {
    std::optional<Error> failure;               ///< empty: it ended with `%`
    std::optional<ippdme::ErrorReport> dme;     ///< the I++ error that ended it, if one did
    std::vector<std::string> data;
    std::vector<ippdme::ErrorReport> notes;
    bool ok() const { return !failure; }
  };

  enum class Link { closed, starting, ready, down };

  asio::strand<asio::any_io_executor> strand;
  IppdmeOptions options;
  std::shared_ptr<spdlog::logger> log;
  tcp::socket socket;
  ippdme::ResponseParser parser;
  std::array<char, 8192> buffer{};

  Link link = Link::closed;
  bool connected = false;                 ///< the socket is open and read
  std::uint64_t link_generation = 0;      ///< bumped per connection: a stale reader stops
  std::string down_reason;                ///< why the link went down
  std::string version;                    ///< GetDMEVersion's answer
  bool need_clear = false;                ///< an error of severity >= 2 is standing on the server
  std::optional<Error> alarm;             ///< an error the driver did not expect: nothing moves until clear_alarm()
  std::uint64_t stop_generation = 0;      ///< bumped by stop(): a motion sees it and ends `stopped`
  bool motion_busy = false;
  DeviceState motion_state = DeviceState::idle;
  bool homed = false;
  Vec3 position;
  bool position_known = false;
  std::optional<double> effective_radius;  ///< ER as the server last reported it
  std::atomic<bool> scanning{false};        ///< scan_contour() may be asked for
  bool scan_hint_sent = false;              ///< ScanUnknownHint in this session

  std::map<std::string, std::shared_ptr<Pending>> pending;  ///< by tag text
  std::shared_ptr<Pending> awaiting_ack;  ///< the command whose `&` the next one waits for
  asio::steady_timer gate;                ///< cancelled when awaiting_ack clears
  std::uint32_t next_tag = 1, next_event_tag = 1;

  struct Prop {
    double requested = 0, used = 0;
  };
  std::map<std::string, Prop> props;      ///< what was set on the server, and what it uses
  /// The limits the server clamped a property to (warning 0504), per
  /// property of the active tool: later requests are capped at them, so a
  /// limit costs one round trip and one warning, not one each request.
  std::map<std::string, std::pair<double, double>> limits;

  std::optional<Clock::time_point> garbage_logged;
  std::size_t garbage_unlogged = 0;

  std::string where() const { return "I++ DME " + options.host + ":" + std::to_string(options.port); }

  template <class F>
  void spawn(F&& f) {
    asio::co_spawn(strand, std::forward<F>(f), asio::detached);
  }

  // --- the wire -------------------------------------------------------------

  Error error(DeviceError e, const std::string& text) const { return make_error(e, where() + ": " + text); }

  void release_gate(const std::shared_ptr<Pending>& p) {
    if (awaiting_ack == p) {
      awaiting_ack.reset();
      gate.cancel();
    }
  }

  void fail_pending(const Error& e, const std::optional<ippdme::ErrorReport>& dme = std::nullopt,
                    const Pending* except = nullptr) {
    for (auto& [tag, p] : pending) {
      if (p.get() == except || p->finished()) continue;
      p->failure = e;
      if (dme && !p->error) p->error = dme;
      p->wake.cancel();
    }
    awaiting_ack.reset();
    gate.cancel();
  }

  void link_lost(const std::string& reason) {
    if (!connected) return;
    connected = false;
    ++link_generation;
    boost::system::error_code ignored;
    socket.shutdown(tcp::socket::shutdown_both, ignored);
    socket.close(ignored);
    down_reason = reason;
    if (link != Link::closed) link = Link::down;
    log->warn("{}: link lost: {}", where(), reason);
    fail_pending(error(DeviceError::disconnected, reason));
  }

  Task<void> read_loop(std::uint64_t generation) {
    auto self = shared_from_this();
    while (connected && generation == link_generation) {
      boost::system::error_code ec;
      const std::size_t n = co_await socket.async_read_some(asio::buffer(buffer), asio::redirect_error(asio::use_awaitable, ec));
      if (generation != link_generation) co_return;
      if (ec) {
        link_lost(ec == asio::error::eof ? "the server closed the connection" : "read failed: " + ec.message());
        co_return;
      }
      const char* p = buffer.data();
      const char* end = p + n;
      while (p != end && generation == link_generation) {
        ippdme::Response r;
        const auto result = parser.parse(p, end, r);
        p += result.consumed;
        if (result.status == ippdme::ParseStatus::complete) on_response(r);
        else if (result.status == ippdme::ParseStatus::bad) on_garbage(parser.bad_line(), parser.bad_reason());
      }
    }
  }

  void on_garbage(const std::string& line, const std::string& why) {
    // A peer that is not an I++ server can send thousands of lines a second: one a second is logged.
    const auto now = Clock::now();
    if (garbage_logged && now - *garbage_logged < std::chrono::seconds(1)) {
      ++garbage_unlogged;
    } else {
      log->warn("{}: garbage on the line: '{}' ({}){}", where(), line, why,
                garbage_unlogged ? " and " + std::to_string(garbage_unlogged) + " more lines not shown" : "");
      garbage_logged = now;
      garbage_unlogged = 0;
    }
    // A stream out of step with its tags cannot be trusted: fail what is
    // pending and drop the link (clear_alarm or open makes it again).
    const std::string reason = "garbage from the server: '" + line + "' (" + why + "); is this an I++ DME server?";
    fail_pending(error(DeviceError::protocol, reason));
    link_lost(reason);
  }

  void on_response(const ippdme::Response& r) {
    log->trace("{} << {} {}{}", where(), r.tag.text(), ippdme::to_string(r.marker),
               r.marker == ippdme::Marker::data ? " " + r.data : r.marker == ippdme::Marker::error ? " " + describe(r.error) : "");
    if (r.tag.event && r.tag.number == 0) return on_event(r);
    const auto it = pending.find(r.tag.text());
    if (it == pending.end()) {
      // A late answer to a command that timed out, or a server that echoes wrong tags.
      log->warn("{}: a '{}' for tag {}, which no pending command has", where(), ippdme::to_string(r.marker), r.tag.text());
      return;
    }
    const auto p = it->second;
    switch (r.marker) {
      case ippdme::Marker::ack:
        p->acked = true;
        release_gate(p);
        return;
      case ippdme::Marker::data:
        p->data.push_back(r.data);
        return;
      case ippdme::Marker::done:
        p->done = true;
        if (p->command == "ClearAllErrors()") need_clear = false;
        release_gate(p);
        p->wake.cancel();
        return;
      case ippdme::Marker::error:
        if (r.error.severity < 2) {
          p->notes.push_back(r.error);
          return;
        }
        // Severity 2 or more aborts every pending transaction, and the
        // server takes nothing but ClearAllErrors (and a few queries) until cleared.
        need_clear = true;
        p->error = r.error;
        release_gate(p);
        p->wake.cancel();
        fail_pending(error(kind_of(r.error), "aborted by the server's " + describe(r.error)), r.error, p.get());
        return;
    }
  }

  void on_event(const ippdme::Response& r) {
    if (r.marker == ippdme::Marker::data) {
      log->debug("{}: event: {}", where(), r.data);
      return;
    }
    if (r.marker != ippdme::Marker::error) return;
    if (r.error.severity < 2) {
      log->info("{}: the server reports {}", where(), describe(r.error));
      return;
    }
    need_clear = true;
    const auto e = error(kind_of(r.error) == DeviceError::probe_in_contact ? DeviceError::alarm : kind_of(r.error),
                         "the server raised " + describe(r.error) + " (E0000); clear the fault to continue");
    log->error("{}", e.message);
    alarm = e;
    fail_pending(e, r.error);
  }

  ippdme::Tag take_tag(bool event) {
    for (;;) {
      ippdme::Tag t;
      t.event = event;
      if (event) {
        t.number = next_event_tag;
        next_event_tag = next_event_tag % 9999 + 1;
      } else {
        t.number = next_tag;
        next_tag = next_tag % 99999 + 1;
      }
      if (!pending.count(t.text())) return t;
    }
  }

  /// Commands a server in its error state still takes.
  static bool allowed_in_error(const std::string& command) {
    return command == "ClearAllErrors()" || command == "AbortE()" || command == "GetErrStatusE()" ||
           command == "GetXtdErrStatus()";
  }

  /// One transaction: waits for the previous command's `&`, writes this one
  /// alone, and waits for its `%`, its error, or `timeout`.
  Task<Outcome> transact(std::string command, milliseconds timeout, bool event = false) {
    auto self = shared_from_this();
    const auto generation = link_generation;
    if (!connected) co_return Outcome{not_connected(), {}, {}, {}};
    if (!allowed_in_error(command)) {
      if (alarm) co_return Outcome{alarm, {}, {}, {}};
      if (need_clear) {
        auto cleared = co_await transact("ClearAllErrors()", options.reply_timeout);
        if (!cleared.ok()) co_return cleared;
      }
    }
    const auto deadline = Clock::now() + std::max(timeout, options.reply_timeout);
    while (awaiting_ack) {
      if (Clock::now() >= deadline) {
        const std::string before = awaiting_ack->command;
        co_return Outcome{error(DeviceError::timeout, "no '&' for " + method_of(before) + " within " +
                                                          std::to_string(options.reply_timeout.count()) + " ms"),
                          {}, {}, {}};
      }
      boost::system::error_code ec;
      gate.expires_at(deadline);
      co_await gate.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      if (!connected || generation != link_generation) co_return Outcome{not_connected(), {}, {}, {}};
    }
    auto p = std::make_shared<Pending>(strand);
    p->tag = take_tag(event);
    p->command = command;
    const std::string key = p->tag.text();
    pending[key] = p;
    awaiting_ack = p;
    const std::string line = key + " " + command + "\r\n";
    log->trace("{} >> {}", where(), key + " " + command);
    boost::system::error_code ec;
    co_await asio::async_write(socket, asio::buffer(line), asio::redirect_error(asio::use_awaitable, ec));
    if (ec && generation == link_generation) link_lost("write failed: " + ec.message());
    while (!p->finished()) {
      p->wake.expires_at(deadline);
      co_await p->wake.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      if (!ec && !p->finished()) {
        p->failure = error(DeviceError::timeout, method_of(command) + " got no " + (p->acked ? "'%'" : "'&'") +
                                                     " within " +
                                                     std::to_string(std::chrono::duration_cast<milliseconds>(
                                                                        std::max(timeout, options.reply_timeout))
                                                                        .count()) +
                                                     " ms");
      }
    }
    pending.erase(key);
    release_gate(p);
    Outcome out;
    out.data = std::move(p->data);
    out.notes = std::move(p->notes);
    for (const auto& note : out.notes)
      if (note.code != 504) log->warn("{}: {}: {}", where(), method_of(command), describe(note));
    if (p->failure) {
      out.failure = p->failure;
      out.dme = p->error;
    } else if (p->error) {
      out.dme = p->error;
      out.failure = error(kind_of(*p->error), describe(*p->error));
    }
    co_return out;
  }

  Error not_connected() const {
    if (link == Link::closed) return error(DeviceError::not_open, "not open");
    return error(DeviceError::disconnected,
                 (down_reason.empty() ? std::string("the link is down") : down_reason) + "; clear the fault to reconnect");
  }

  /// The outcome's error, raising the alarm when the server raised an error
  /// the caller did not expect (nothing moves until the operator clears it).
  Error unexpected(const Outcome& o) {
    Error e = *o.failure;
    if (o.dme || e.code == DeviceError::timeout) {
      if (!alarm) alarm = e;
    }
    return e;
  }

  // --- session --------------------------------------------------------------

  Task<Result<void>> connect() {
    auto self = shared_from_this();
    boost::system::error_code ec;
    socket.close(ec);
    tcp::resolver resolver(strand);
    asio::steady_timer timer(strand);
    timer.expires_after(options.connect_timeout);
    bool timed_out = false;
    timer.async_wait([&](const boost::system::error_code& e) {
      if (e) return;
      timed_out = true;
      resolver.cancel();
      boost::system::error_code ignored;
      socket.close(ignored);
    });
    const auto endpoints = co_await resolver.async_resolve(options.host, std::to_string(options.port),
                                                           asio::redirect_error(asio::use_awaitable, ec));
    if (!ec) co_await asio::async_connect(socket, endpoints, asio::redirect_error(asio::use_awaitable, ec));
    timer.cancel();
    if (timed_out)
      co_return error(DeviceError::timeout, "cannot connect within " + std::to_string(options.connect_timeout.count()) +
                                                " ms; check that the controller is on and the host and port are right");
    if (ec)
      co_return error(DeviceError::disconnected,
                      "cannot connect: " + ec.message() + "; check that the controller is on and the host and port are right");
    socket.set_option(tcp::no_delay(true), ec);
    parser.reset();
    connected = true;
    ++link_generation;
    need_clear = false;
    alarm.reset();
    awaiting_ack.reset();
    props.clear();
    limits.clear();
    down_reason.clear();
    spawn([self, generation = link_generation]() { return self->read_loop(generation); });
    co_return Result<void>{};
  }

  /// Connects and runs the session's start (the file comment).
  Task<Result<void>> start_session() {
    auto self = shared_from_this();
    if (auto c = co_await connect(); !c) co_return c;
    link = Link::starting;
    auto fail = [&](const Error& e) -> Result<void> {
      link_lost(e.message);
      return e;
    };
    // A previous client may have left a session open: end it. With none
    // open the server answers an error, which is expected (cleared below).
    auto ended = co_await transact("EndSession()", options.reply_timeout);
    if (!ended.ok() && !ended.dme) co_return fail(*ended.failure);
    if (ended.dme && ended.dme->code == 514) {
      // The previous client left the server in its error state too: the
      // EndSession was refused. Clear (transact does, need_clear) and end it.
      ended = co_await transact("ClearAllErrors()", options.reply_timeout);
      if (!ended.ok()) co_return fail(*ended.failure);
      ended = co_await transact("EndSession()", options.reply_timeout);
      if (!ended.ok() && !ended.dme) co_return fail(*ended.failure);
    }
    auto started = co_await transact("StartSession()", options.reply_timeout);
    if (!started.ok()) co_return fail(*started.failure);
    auto v = co_await transact("GetDMEVersion()", options.reply_timeout);
    if (v.ok()) {
      std::optional<std::string> found;
      for (const auto& d : v.data)
        if ((found = ippdme::parse_dme_version(d))) break;
      version = found.value_or("unknown");
    } else if (v.dme && v.dme->code == 501) {
      version = "1.4";  // 1.3 or 1.4: no GetDMEVersion; the 1.4 forms are used
    } else {
      co_return fail(*v.failure);
    }
    log->info("{}: server version {}", where(), version);
    auto report = co_await transact("OnPtMeasReport(X(),Y(),Z(),IJK(),ER())", options.reply_timeout);
    if (!report.ok()) co_return fail(*report.failure);
    scan_hint_sent = false;
    scanning = false;
    if (options.scanning) {
      auto scan_report = co_await transact("OnScanReport(X(),Y(),Z(),IJK())", options.reply_timeout);
      if (scan_report.ok()) {
        scanning = true;
      } else if (scan_report.dme) {
        log->warn("{}: this server cannot report scans ({}): probing by touch", where(), describe(*scan_report.dme));
      } else {
        co_return fail(*scan_report.failure);
      }
    }
    if (auto h = co_await is_homed(); !h) co_return fail(h.error());
    if (!options.tool.empty()) {
      if (auto t = co_await change_tool(); !t) co_return fail(t.error());
    }
    if (auto p = co_await set_probe_properties(); !p) co_return fail(p.error());
    if (auto g = co_await read_position(); !g) co_return fail(g.error());
    link = Link::ready;
    co_return Result<void>{};
  }

  Task<Result<void>> is_homed() {
    auto self = shared_from_this();
    auto r = co_await transact("IsHomed()", options.reply_timeout);
    if (!r.ok()) co_return unexpected(r);
    for (const auto& d : r.data) {
      auto items = ippdme::parse_elements(d);
      const ippdme::Element* e = items ? ippdme::find_call(*items, "IsHomed") : nullptr;
      auto v = e ? ippdme::numbers_of(*e) : std::nullopt;
      if (v && v->size() == 1) {
        homed = (*v)[0] != 0;
        co_return Result<void>{};
      }
    }
    co_return error(DeviceError::protocol, "IsHomed() answered no IsHomed(0|1) line");
  }

  Task<Result<void>> change_tool() {
    auto self = shared_from_this();
    auto listed = co_await transact("EnumTools()", options.reply_timeout);
    if (!listed.ok()) co_return unexpected(listed);
    std::string tools;
    for (const auto& d : listed.data) {
      auto items = ippdme::parse_elements(d);
      if (items && !items->empty()) tools += (tools.empty() ? "" : ", ") + (*items)[0].text;
    }
    log->info("{}: tools: {}", where(), tools.empty() ? "(none listed)" : tools);
    const std::string quoted = "\"" + options.tool + "\"";
    auto found = co_await transact("FindTool(" + quoted + ")", options.reply_timeout);
    if (!found.ok()) {
      Error e = *found.failure;
      if (found.dme) {
        need_clear = true;  // cleared before the next command; the session start fails here anyway
        e = error(DeviceError::rejected, "tool " + quoted + " not found (" + describe(*found.dme) + "); the server has: " +
                                             (tools.empty() ? "no tools listed" : tools) + "; set machine.ippdme.tool");
      }
      co_return e;
    }
    auto changed = co_await transact("ChangeTool(" + quoted + ")", options.tool_change_timeout);
    if (!changed.ok()) co_return unexpected(changed);
    props.clear();  // the tool's Act values went back to Def
    limits.clear();
    position_known = false;
    log->info("{}: tool {} active", where(), quoted);
    co_return Result<void>{};
  }

  /// SetProp(name(value)) unless that value was the last asked for; yields
  /// the value the server uses (read back when it clamped it, warning 0504).
  Task<Result<double>> set_prop(std::string name, double value) {
    auto self = shared_from_this();
    if (auto l = limits.find(name); l != limits.end()) value = std::clamp(value, l->second.first, l->second.second);
    if (auto it = props.find(name); it != props.end() && it->second.requested == value) co_return it->second.used;
    auto r = co_await transact("SetProp(" + name + "(" + ippdme::format_number(value) + "))", options.reply_timeout);
    if (!r.ok()) co_return unexpected(r);
    double used = value;
    const auto clamp = std::find_if(r.notes.begin(), r.notes.end(), [](const auto& n) { return n.code == 504; });
    if (clamp != r.notes.end()) {
      auto read = co_await get_prop(name);
      if (!read) co_return read.error();
      used = *read;
      auto& limit = limits.try_emplace(name, -HUGE_VAL, HUGE_VAL).first->second;
      (used < value ? limit.second : limit.first) = used;
      log->warn("{}: SetProp({}({})) was clamped ({}): the server uses {}; later requests are capped at it", where(), name,
                ippdme::format_number(value), describe(*clamp), ippdme::format_number(used));
    }
    props[name] = Prop{value, used};
    co_return used;
  }

  Task<Result<double>> get_prop(std::string name) {
    auto self = shared_from_this();
    auto r = co_await transact("GetProp(" + name + "())", options.reply_timeout);
    if (!r.ok()) co_return unexpected(r);
    for (const auto& d : r.data) {
      auto items = ippdme::parse_elements(d);
      const ippdme::Element* e = items ? ippdme::find_call(*items, name) : nullptr;
      auto v = e ? ippdme::numbers_of(*e) : std::nullopt;
      if (v && v->size() == 1) co_return (*v)[0];
    }
    co_return error(DeviceError::protocol, "GetProp(" + name + "()) answered no value");
  }

  Task<Result<void>> set_probe_properties() {
    auto self = shared_from_this();
    const std::pair<const char*, double> wanted[] = {
        {"Tool.PtMeasPar.Approach", options.approach_mm},
        {"Tool.PtMeasPar.Search", options.search_mm},
        {"Tool.PtMeasPar.Retract", options.retract_mm},
        {"Tool.PtMeasPar.Speed", options.touch_feed_mm_per_min / 60.0},
        {"Tool.GoToPar.Speed", options.travel_feed_mm_per_min / 60.0},
    };
    std::string summary;
    for (const auto& [name, value] : wanted) {
      auto set = co_await set_prop(name, value);
      if (!set) co_return set.error();
      auto read = co_await get_prop(name);
      if (!read) co_return read.error();
      summary += (summary.empty() ? "" : ", ") + std::string(name) + " " + ippdme::format_number(*read);
    }
    log->info("{}: {}", where(), summary);
    co_return Result<void>{};
  }

  Task<Result<Vec3>> read_position() {
    auto self = shared_from_this();
    auto r = co_await transact("Get(X(),Y(),Z())", options.reply_timeout);
    if (!r.ok()) co_return unexpected(r);
    for (const auto& d : r.data) {
      if (auto p = ippdme::parse_point(d)) {
        position = p->centre;
        position_known = true;
        co_return position;
      }
    }
    co_return error(DeviceError::protocol, "Get(X(),Y(),Z()) answered no X(), Y(), Z()");
  }

  // --- operations -------------------------------------------------------------

  std::optional<Error> not_ready() const {
    switch (link) {
      case Link::ready: break;
      case Link::closed: return error(DeviceError::not_open, "not open");
      case Link::starting: return error(DeviceError::busy, "the session is starting");
      case Link::down: return not_connected();
    }
    if (alarm) return alarm;
    return std::nullopt;
  }

  std::optional<Error> motion_precondition() const {
    if (auto e = not_ready()) return e;
    if (motion_busy) return error(DeviceError::busy, "another motion is in progress");
    return std::nullopt;
  }

  milliseconds motion_timeout(double length_mm, double speed_mm_per_s) const {
    const double seconds = length_mm / std::max(speed_mm_per_s, 1e-3);
    return milliseconds(static_cast<long long>(3000 * seconds)) + options.motion_margin;
  }

  Error stopped() const { return error(DeviceError::stopped, "stopped"); }

  /// Motion operations run one at a time; `body` yields their result.
  template <class T, class Body>
  void motion(DeviceState state, Handler<T> done, Body body) {
    spawn([self = shared_from_this(), state, done = std::move(done), body = std::move(body)]() mutable -> Task<void> {
      if (auto e = self->motion_precondition()) {
        done(*e);
        co_return;
      }
      self->motion_busy = true;
      self->motion_state = state;
      Result<T> r = co_await body(*self);
      self->motion_busy = false;
      self->motion_state = DeviceState::idle;
      done(std::move(r));
    });
  }

  Task<Result<Vec3>> do_home() {
    auto self = shared_from_this();
    const auto stop = stop_generation;
    auto r = co_await transact("Home()", options.home_timeout);
    if (stop != stop_generation) co_return stopped();
    position_known = false;
    if (!r.ok()) co_return unexpected(r);
    if (auto h = co_await is_homed(); !h) co_return h.error();
    if (!homed) {
      alarm = error(DeviceError::alarm, "Home() ended but IsHomed() answers 0");
      co_return *alarm;
    }
    co_return co_await read_position();
  }

  Task<Result<void>> know_position() {
    auto self = shared_from_this();
    if (position_known) co_return Result<void>{};
    auto p = co_await read_position();
    if (!p) co_return p.error();
    co_return Result<void>{};
  }

  Task<Result<Vec3>> do_move(Vec3 target, double feed) {
    auto self = shared_from_this();
    if (auto inside = options.envelope.check(target); !inside) co_return inside.error();
    const auto stop = stop_generation;
    if (auto k = co_await know_position(); !k) co_return k.error();
    const Vec3 start = position;
    const double speed = (feed > 0 ? feed : options.travel_feed_mm_per_min) / 60.0;
    auto used = co_await set_prop("Tool.GoToPar.Speed", speed);
    if (!used) co_return used.error();
    if (stop != stop_generation) co_return stopped();
    const double length = norm(sub(target, start));
    auto r = co_await transact("GoTo(" + xyz(target) + ")", motion_timeout(length, *used));
    if (stop != stop_generation) {
      position_known = false;
      co_return stopped();
    }
    if (r.ok()) {
      position = target;
      co_return target;
    }
    position_known = false;
    if (r.dme && (r.dme->code == 1001 || r.dme->code == 2504))
      co_return co_await back_off("GoTo" + point_text(target), start, *r.dme);
    co_return unexpected(r);
  }

  /// An unexpected hit on GoTo: the motion stopped; back off the way it came
  /// and report where.
  Task<Result<Vec3>> back_off(std::string what, Vec3 start, ippdme::ErrorReport hit) {
    auto self = shared_from_this();
    auto at = co_await read_position();  // clears the error first (transact)
    if (!at) co_return at.error();
    const Vec3 contact = *at;
    const Vec3 way_back = sub(start, contact);
    const double room = norm(way_back);
    std::string backed = "stayed there";
    if (room > 1e-6) {
      const Vec3 to = add(contact, mul(std::min(options.retract_mm, room) / room, way_back));
      auto back = co_await transact("GoTo(" + xyz(to) + ")", motion_timeout(room, options.travel_feed_mm_per_min / 60));
      if (!back.ok()) co_return unexpected(back);
      position = to;
      position_known = true;
      backed = "backed off to " + point_text(to);
    }
    const std::string text = what + " met the part at " + point_text(contact) + " (" + describe(hit) + "); " + backed;
    log->warn("{}: {}", where(), text);
    co_return error(DeviceError::probe_in_contact, text);
  }

  /// The ball centre as the daemon's stylus radius sees it (the file comment).
  Vec3 compensated(const ippdme::PointData& p, const Vec3& commanded_normal) {
    if (!p.radius) return p.centre;
    if (!effective_radius || std::abs(*effective_radius - *p.radius) > 1e-6) {
      if (std::abs(*p.radius - options.stylus_radius_mm) > 1e-6)
        log->warn("{}: the server reports an effective ball radius ER({}) but probe.stylus_radius is {}: the hits are "
                  "compensated with the server's radius",
                  where(), ippdme::format_number(*p.radius), ippdme::format_number(options.stylus_radius_mm));
      effective_radius = p.radius;
    }
    const Vec3 n = p.normal.value_or(commanded_normal);
    return add(p.centre, mul(options.stylus_radius_mm - *p.radius, n));
  }

  /// The last stretch of a probe move, shorter than a PtMeas can search: a
  /// GoTo at the probing speed; the part met on the way stops it (error
  /// 1001), and the stylus backs off: probe_in_contact, with no point, since
  /// a GoTo latches none.
  Task<Result<ProbeOutcome>> short_probe(Vec3 from, Vec3 target, double speed_mm_per_s) {
    auto self = shared_from_this();
    auto used = co_await set_prop("Tool.GoToPar.Speed", speed_mm_per_s);
    if (!used) co_return used.error();
    auto r = co_await transact("GoTo(" + xyz(target) + ")", motion_timeout(norm(sub(target, from)), *used));
    if (r.ok()) {
      position = target;
      position_known = true;
      co_return ProbeOutcome{false, target};
    }
    position_known = false;
    if (r.dme && (r.dme->code == 1001 || r.dme->code == 2504)) {
      auto b = co_await back_off("a short probe move to " + point_text(target), from, *r.dme);
      co_return b.error();
    }
    co_return unexpected(r);
  }

  /// `p` moved into the envelope by a tenth of a micrometre on each axis
  /// where it lies closer to a face (and the envelope is wider than that).
  Vec3 inset(Vec3 p) const {
    constexpr double k_margin = 1e-4;  // mm; the wire rounds to 1e-6
    auto in = [&](double v, double lo, double hi) {
      return hi - lo > 2 * k_margin ? std::clamp(v, lo + k_margin, hi - k_margin) : v;
    };
    const auto& e = options.envelope;
    return {in(p.x, e.min.x, e.max.x), in(p.y, e.min.y, e.max.y), in(p.z, e.min.z, e.max.z)};
  }

  Task<Result<ProbeOutcome>> do_probe(Vec3 target, double feed) {
    auto self = shared_from_this();
    if (auto inside = options.envelope.check(target); !inside) co_return inside.error();
    if (!(feed > 0)) co_return error(DeviceError::rejected, "a probe move needs a positive feed");
    const auto stop = stop_generation;
    if (auto k = co_await know_position(); !k) co_return k.error();
    // The server finds PtMeas's approach point and the end of its search
    // from the nominal point and IJK as sent, each rounded to the wire's
    // nanometre: a probe move from (or to) a point on the envelope's face,
    // as from home at its corner, would be refused as outside the machine
    // (1008) by that rounding. Both ends keep a tenth of a micrometre inside.
    target = inset(target);
    const Vec3 origin = position;
    const double total = norm(sub(target, origin));
    if (total < 1e-6) co_return ProbeOutcome{false, origin};
    const Vec3 u = mul(1.0 / total, sub(target, origin));  // probing direction
    const Vec3 n = mul(-1.0, u);                            // IJK: back toward the stylus
    auto speed = co_await set_prop("Tool.PtMeasPar.Speed", feed / 60.0);
    if (!speed) co_return speed.error();
    constexpr double k_min_search = 0.05;
    auto lower_limit = [&](const char* name, double fallback) {
      const auto l = limits.find(name);
      return l == limits.end() ? fallback : std::max(fallback, l->second.first);
    };
    for (int chunk = 0; chunk < 10000; ++chunk) {
      if (stop != stop_generation) co_return stopped();
      const Vec3 s = inset(position);
      const double remaining = dot(sub(target, s), u);
      if (remaining <= 1e-4) co_return ProbeOutcome{false, position};
      const double r = effective_radius.value_or(options.stylus_radius_mm);
      // Approach + r + Search = the length to probe, so that the approach
      // point is where the stylus stands and the end of search the target.
      // Shorter than a PtMeas can search (r + the server's least Search):
      // the PtMeas would first back away from the stylus, into what may be
      // the part behind it, so the rest is a GoTo at the probing speed.
      const double min_approach = lower_limit("Tool.PtMeasPar.Approach", 0.0);
      const double min_search = lower_limit("Tool.PtMeasPar.Search", k_min_search);
      if (remaining < r + min_approach + min_search + 1e-6) co_return co_await short_probe(s, target, *speed);
      double approach = std::clamp(remaining - r - min_search, min_approach, std::max(min_approach, options.approach_mm));
      double search = remaining - r - approach;
      auto a = co_await set_prop("Tool.PtMeasPar.Approach", approach);
      if (!a) co_return a.error();
      auto q = co_await set_prop("Tool.PtMeasPar.Search", search);
      if (!q) co_return q.error();
      approach = *a;
      search = *q;
      // A lower limit just learned (a clamp from below): plan again with it.
      if (approach + r + search > remaining + 1e-6) continue;
      const Vec3 nominal = add(s, mul(approach + r, u));
      const Vec3 end = add(nominal, mul(search, u));
      const Vec3 approach_point = s;
      if (auto inside = options.envelope.check(approach_point); !inside) co_return inside.error();
      if (stop != stop_generation) co_return stopped();
      const double length = norm(sub(end, approach_point)) + norm(sub(approach_point, s));
      auto m = co_await transact("PtMeas(" + xyz(nominal) + "," + ijk(n) + ")", motion_timeout(length, *speed));
      if (stop != stop_generation) {
        position_known = false;
        co_return stopped();
      }
      if (m.ok()) {
        std::optional<ippdme::PointData> hit;
        std::string why = "no data line";
        for (const auto& d : m.data)
          if ((hit = ippdme::parse_point(d, &why))) break;
        position_known = false;
        if (!hit) {
          alarm = error(DeviceError::protocol, "PtMeas answered no point: " + why);
          co_return *alarm;
        }
        const Vec3 contact = compensated(*hit, n);
        if (auto at = co_await read_position(); !at) co_return at.error();
        co_return ProbeOutcome{true, contact};
      }
      position_known = false;
      if (!m.dme || m.dme->code != 1006) {
        if (m.dme && (m.dme->code == 1001 || m.dme->code == 2504)) {
          // Contact outside the search (on the way to the approach point):
          // the machine stopped in contact; back off the way it came.
          auto b = co_await back_off("PtMeas from " + point_text(s), s, *m.dme);
          co_return b.error();
        }
        co_return unexpected(m);
      }
      // A miss: on along the line from where the search ended.
      auto at = co_await read_position();
      if (!at) co_return at.error();
      if (dot(sub(*at, s), u) < 0.5 * dot(sub(end, s), u)) {
        // This server returns to the approach point after a miss: go to the
        // end of that search (just searched, so free) before the next one.
        auto go = co_await transact("GoTo(" + xyz(end) + ")", motion_timeout(norm(sub(end, *at)), *speed));
        if (!go.ok()) co_return unexpected(go);
        position = end;
      }
      if (dot(sub(target, end), u) <= 1e-4) co_return ProbeOutcome{false, position};
    }
    co_return error(DeviceError::protocol, "PtMeas made no progress toward " + point_text(target));
  }

  /// Whether the server takes the 1.4.3 form of ScanInPlaneEndIsSphere.
  bool new_scan_form() const {
    int major = 0, minor = 0, patch = 0;
    if (std::sscanf(version.c_str(), "%d.%d.%d", &major, &minor, &patch) < 2) return false;
    return major > 1 || (major == 1 && (minor > 4 || (minor == 4 && patch >= 3)));
  }

  Task<Result<std::vector<ScanPoint>>> do_scan(ContourScanRequest q) {
    auto self = shared_from_this();
    if (!scanning) co_return error(DeviceError::unsupported, "no scanning probe (probe.kind, or the server refused scans)");
    if (auto inside = options.envelope.check(q.start); !inside) co_return inside.error();
    const auto stop = stop_generation;
    const double r = effective_radius.value_or(options.stylus_radius_mm);
    const Vec3 plane = mul(1.0 / std::max(norm(q.plane_normal), 1e-12), q.plane_normal);
    Vec3 in_plane = sub(q.start_normal, mul(dot(q.start_normal, plane), plane));
    Vec3 along = sub(q.direction, mul(dot(q.direction, plane), plane));
    if (norm(in_plane) < 1e-9 || norm(along) < 1e-9)
      co_return error(DeviceError::rejected, "a contour scan needs a start normal and a direction in the plane");
    in_plane = mul(1.0 / norm(in_plane), in_plane);
    along = mul(1.0 / norm(along), along);
    const double step = std::max(q.step_mm, 0.01);
    // The surface point of the touch, the way to go, the stop sphere round it.
    const Vec3 s = sub(q.start, mul(r, in_plane));
    const Vec3 d = add(s, mul(std::max(5 * step, 5.0), along));
    const double diameter = 2 * (r + 2 * step);
    if (auto inside = options.envelope.check(d); !inside) co_return inside.error();
    auto speed = co_await set_prop("Tool.ScanPar.Speed", q.feed_mm_per_min / 60.0);
    if (!speed) co_return speed.error();
    // The implicit PtMeas at the start approaches from [probe] approach out
    // along the start normal (where the caller has put the stylus).
    for (const auto& [name, value] : {std::pair<const char*, double>{"Tool.PtMeasPar.Approach", options.approach_mm},
                                      {"Tool.PtMeasPar.Search", options.search_mm}}) {
      auto set = co_await set_prop(name, value);
      if (!set) co_return set.error();
    }
    if (!scan_hint_sent) {
      auto hint = co_await transact("ScanUnknownHint(" + ippdme::format_number(r) + ")", options.reply_timeout);
      if (!hint.ok()) co_return unexpected(hint);
      scan_hint_sent = true;
    }
    if (stop != stop_generation) co_return stopped();
    auto n = [](double v) { return ippdme::format_number(v); };
    auto v3 = [&](Vec3 p) { return n(p.x) + "," + n(p.y) + "," + n(p.z); };
    const bool new_form = new_scan_form();
    std::string args = v3(s) + "," + v3(in_plane) + ",";
    if (new_form) args += v3(plane) + ",";
    args += v3(d) + "," + n(step) + "," + v3(s) + "," + n(diameter) + ",";
    if (new_form) args += "1,";
    args += v3(in_plane);
    auto scanned = co_await transact("ScanInPlaneEndIsSphere(" + args + ")",
                                     motion_timeout(q.max_length_mm + 2 * options.approach_mm, *speed));
    position_known = false;
    if (stop != stop_generation) co_return stopped();
    if (!scanned.ok()) {
      if (scanned.dme && (scanned.dme->code == 501 || scanned.dme->code == 502 || scanned.dme->code == 508)) {
        // This tool or this server cannot scan (so): probe by touch from now on.
        scanning = false;
        need_clear = true;
        log->warn("{}: the server refused the contour scan ({}): probing by touch from now on", where(),
                  describe(*scanned.dme));
        co_return error(DeviceError::unsupported, "the server refused the contour scan: " + describe(*scanned.dme));
      }
      co_return unexpected(scanned);
    }
    std::vector<ScanPoint> points;
    for (const auto& line : scanned.data) {
      std::string why;
      auto numbers = ippdme::parse_scan_numbers(line, 6, &why);
      if (!numbers) {
        alarm = error(DeviceError::protocol, "a scan line that is not X,Y,Z,I,J,K numbers: " + why);
        co_return *alarm;
      }
      for (std::size_t k = 0; k + 6 <= numbers->size(); k += 6) {
        const auto& v = *numbers;
        Vec3 normal{v[k + 3], v[k + 4], v[k + 5]};
        const double length = norm(normal);
        normal = length > 0 ? mul(1.0 / length, normal) : in_plane;
        ippdme::PointData p{{v[k], v[k + 1], v[k + 2]}, normal, effective_radius};
        points.push_back({compensated(p, normal), normal});
      }
    }
    if (points.size() < 3) {
      co_return error(DeviceError::protocol, "the contour scan gave " + std::to_string(points.size()) + " points");
    }
    if (auto at = co_await read_position(); !at) co_return at.error();
    co_return points;
  }

  Task<void> do_stop() {
    auto self = shared_from_this();
    ++stop_generation;
    if (!connected || link != Link::ready) co_return;
    // AbortE goes on the fast queue; after its '%', ClearAllErrors.
    auto aborted = co_await transact("AbortE()", options.reply_timeout, true);
    position_known = false;
    if (!aborted.ok()) {
      log->warn("{}: AbortE: {}", where(), aborted.failure->message);
      co_return;
    }
    auto cleared = co_await transact("ClearAllErrors()", options.reply_timeout);
    if (!cleared.ok()) log->warn("{}: ClearAllErrors after AbortE: {}", where(), cleared.failure->message);
  }

  Task<Result<void>> do_clear_alarm() {
    auto self = shared_from_this();
    if (motion_busy) co_return error(DeviceError::busy, "a motion is in progress");
    if (link == Link::closed) co_return error(DeviceError::not_open, "not open");
    if (link == Link::down || !connected) {
      log->info("{}: reconnecting", where());
      auto r = co_await start_session();
      if (!r) co_return r;
      log->info("{}: session started again", where());
      co_return Result<void>{};
    }
    alarm.reset();
    auto cleared = co_await transact("ClearAllErrors()", options.reply_timeout);
    if (!cleared.ok()) co_return unexpected(cleared);
    position_known = false;
    co_return Result<void>{};
  }

  Task<void> do_close() {
    auto self = shared_from_this();
    if (link == Link::closed && !connected) co_return;
    const bool was_ready = link == Link::ready;
    link = Link::closed;
    if (connected && was_ready) {
      ++stop_generation;
      alarm.reset();
      auto ended = co_await transact("EndSession()", std::min(options.reply_timeout, milliseconds(2000)));
      if (!ended.ok()) log->debug("{}: EndSession: {}", where(), ended.failure->message);
    }
    fail_pending(error(DeviceError::stopped, "device closed"));
    connected = false;
    ++link_generation;
    boost::system::error_code ignored;
    socket.close(ignored);
    log->info("{}: closed", where());
  }

  DeviceStatus status() const {
    DeviceStatus s;
    s.position = position;
    s.homed = homed;
    if (link == Link::closed) {
      s.state = DeviceState::disconnected;
      s.detail = "not open";
    } else if (link == Link::down || link == Link::starting) {
      s.state = DeviceState::disconnected;
      s.detail = link == Link::down ? down_reason : "the session is starting";
    } else if (alarm) {
      s.state = DeviceState::alarm;
      s.detail = alarm->message;
    } else if (motion_busy) {
      s.state = motion_state;
    } else {
      s.state = DeviceState::idle;
    }
    return s;
  }
};

IppdmeDevice::IppdmeDevice(asio::any_io_executor executor, IppdmeOptions options, std::shared_ptr<spdlog::logger> log)
    : impl_(std::make_shared<Impl>(std::move(executor), std::move(options), std::move(log))) {}

IppdmeDevice::~IppdmeDevice() {
  // Close on the strand; the Impl lives on in the coroutines that still hold it.
  impl_->spawn([impl = impl_]() { return impl->do_close(); });
}

DeviceInfo IppdmeDevice::info() const {
  return {impl_->where() + (impl_->version.empty() ? "" : " (version " + impl_->version + ")"), MachineKind::table};
}

std::string IppdmeDevice::server_version() const { return impl_->version; }

void IppdmeDevice::open(Handler<void> done) {
  impl_->spawn([impl = impl_, done = std::move(done)]() mutable -> Task<void> {
    if (impl->link == Impl::Link::ready) {
      done(Result<void>{});
      co_return;
    }
    if (impl->link == Impl::Link::starting) {
      done(impl->error(DeviceError::busy, "the session is already starting"));
      co_return;
    }
    auto r = co_await impl->start_session();
    if (!r) impl->link = Impl::Link::closed;
    done(std::move(r));
  });
}

void IppdmeDevice::close() {
  impl_->spawn([impl = impl_]() { return impl->do_close(); });
}

void IppdmeDevice::home(Handler<Vec3> done) {
  impl_->motion<Vec3>(DeviceState::homing, std::move(done), [](Impl& i) { return i.do_home(); });
}

void IppdmeDevice::move_to(Vec3 target, double feed, Handler<Vec3> done) {
  impl_->motion<Vec3>(DeviceState::moving, std::move(done), [target, feed](Impl& i) { return i.do_move(target, feed); });
}

void IppdmeDevice::probe(Vec3 target, double feed, Handler<ProbeOutcome> done) {
  impl_->motion<ProbeOutcome>(DeviceState::probing, std::move(done),
                              [target, feed](Impl& i) { return i.do_probe(target, feed); });
}

void IppdmeDevice::query_status(Handler<DeviceStatus> done) {
  impl_->spawn([impl = impl_, done = std::move(done)]() mutable -> Task<void> {
    if (impl->link == Impl::Link::ready && !impl->motion_busy && !impl->alarm) {
      auto p = co_await impl->read_position();
      if (!p) impl->log->debug("{}: status: {}", impl->where(), p.error().message);
    }
    done(impl->status());
  });
}

void IppdmeDevice::stop() {
  impl_->spawn([impl = impl_]() { return impl->do_stop(); });
}

void IppdmeDevice::clear_alarm(Handler<void> done) {
  impl_->spawn([impl = impl_, done = std::move(done)]() mutable -> Task<void> {
    auto r = co_await impl->do_clear_alarm();
    done(std::move(r));
  });
}

void IppdmeDevice::start_stream(std::function<void(const ArmSample&)>, Handler<void> ended) {
  asio::post(impl_->strand, [impl = impl_, ended = std::move(ended)]() mutable {
    ended(impl->error(DeviceError::unsupported, "a CMM has no sample stream"));
  });
}

void IppdmeDevice::stop_stream() {}

bool IppdmeDevice::can_scan_contours() const { return impl_->scanning; }

void IppdmeDevice::scan_contour(const ContourScanRequest& request, Handler<std::vector<ScanPoint>> done) {
  impl_->motion<std::vector<ScanPoint>>(DeviceState::probing, std::move(done),
                                         [request](Impl& i) { return i.do_scan(request); });
}

}  // namespace lamina::drivers
