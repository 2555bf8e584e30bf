#pragma once
// A CMM controller behind the Device interface, through I++ DME over TCP
// (DESIGN.md section 4.8; IPPDME.md has the facts of the specification).
//
//   open:  connect ─► EndSession (a previous client may have left one open;
//          its error is expected and cleared) ─► StartSession ─► GetDMEVersion
//          (error 0501: a 1.3 / 1.4 server) ─► OnPtMeasReport(X(),Y(),Z(),IJK(),ER())
//          ─► IsHomed ─► [EnumTools ─► FindTool ─► ChangeTool] ─► SetProp of
//          Tool.PtMeasPar.Approach/Search/Retract/Speed and Tool.GoToPar.Speed
//          from [probe] and [machine] (each read back: a value the server
//          clamped, warning 0504, is logged with the value it uses) ─► Get(X(),Y(),Z())
//   home:  Home() ─► IsHomed() ─► Get(X(),Y(),Z())
//   move:  [SetProp(Tool.GoToPar.Speed(v))] GoTo(X(x),Y(y),Z(z))
//          an unexpected hit (error 1001 / 2504): ClearAllErrors, Get where
//          it stopped, back off along the way it came, probe_in_contact naming both
//   probe: PtMeas(X(),Y(),Z(),IJK()) from where the stylus stands toward the
//          target (below); error 1006 (surface not found) is a miss
//   scan:  [SetProp(Tool.ScanPar.Speed(v))] [ScanUnknownHint(r)]
//          ScanInPlaneEndIsSphere(...) in the 1.4.3 form (plane normal and n)
//          from a 1.4.3 or later server, else the 1.4 form; points come as
//          OnScanReport(X(),Y(),Z(),IJK()) says, several to a line
//   stop:  AbortE() (the fast queue) ─► its % ─► ClearAllErrors()
//   close: EndSession()
//
// Transactions: one command per write, and the next command only after the
// previous one's `&` (a strict server refuses two in one read). Responses
// are matched to commands by tag; E0000 lines (the server's own errors and
// event reports) are handled whenever they come. An error of severity 2 or
// more aborts every pending transaction. The errors the driver expects (a
// miss, a hit on GoTo, the EndSession at open, 0501 from GetDMEVersion) are
// cleared with ClearAllErrors before the next command; any other puts the
// device in alarm until clear_alarm(), so nothing moves again until the
// operator has seen it. Every error names host:port and the I++ error
// (number, severity, method, text). Garbage on the line, a dropped link or a
// timeout fail the pending operation; the link is re-made (connect and the
// whole session start) by clear_alarm() or open().
//
// A probe move becomes PtMeas as IPPDME.md describes it: the nominal point
// X and the properties are chosen so that the approach point
// X + (Approach + r) * IJK is where the stylus stands and the end of search
// X - Search * IJK is the target, with IJK pointing back toward the stylus.
// A move longer than the server's Search allows (a value it clamps) is
// probed in several PtMeas, each from where the last one ended; a stretch
// shorter than a PtMeas can search (r plus the server's least Search) is a
// GoTo at the probing speed, since a PtMeas would first back away from the
// stylus, into what may be the part. A contact outside a search (on a GoTo,
// or on a PtMeas's way to its approach point) stops the machine in contact:
// the driver backs off the way it came before it reports it. The result
// is the ball centre the server reports; when it reports an effective ball
// radius ER that is not the configured stylus radius, the centre is moved
// along the reported IJK by their difference, so that the daemon's stylus
// compensation (which uses the configured radius) yields the server's
// surface point, centre - ER * IJK.
//
// A contour scan starts on the surface point of the touch it is given (its
// ball centre less the ball radius along the in-plane normal), approached
// along that normal in the level plane, so both forms scan the level plane:
// the 1.4 form's plane is spanned by that normal and the direction point.
// It stops at the first return into a sphere round that point of diameter
// 2 (r + 2 StepW), retracting along the start normal.
//
// Units: mm, and mm/s for the speeds set on the server.

#include <chrono>
#include <memory>
#include <string>

#include <boost/asio/any_io_executor.hpp>
#include <spdlog/logger.h>

#include "drivers/device.hpp"
#include "drivers/envelope.hpp"

namespace lamina::drivers {

struct IppdmeOptions {
  std::string host = "127.0.0.1";
  int port = 1294;
  std::string tool;                       ///< the server's tool name; "" keeps the active tool
  Envelope envelope{{0, 0, 0}, {300, 300, 200}};
  double stylus_radius_mm = 1.0;          ///< [probe] stylus_radius: what the hits are compensated with
  double approach_mm = 5.0;               ///< [probe] approach: Tool.PtMeasPar.Approach
  double search_mm = 5.0;                 ///< [probe] search: Tool.PtMeasPar.Search
  double retract_mm = 2.0;                ///< [probe] retract: Tool.PtMeasPar.Retract
  double touch_feed_mm_per_min = 300;     ///< [probe] touch_feed: Tool.PtMeasPar.Speed
  double travel_feed_mm_per_min = 3000;   ///< [machine] travel_feed: Tool.GoToPar.Speed
  bool scanning = false;                  ///< [probe] kind = "scanning": the tool is an analog scanning probe
  std::chrono::milliseconds connect_timeout{5000};
  std::chrono::milliseconds reply_timeout{5000};    ///< a command that does not move the machine
  std::chrono::milliseconds motion_margin{5000};    ///< added to three times a motion's nominal time
  std::chrono::milliseconds home_timeout{180000};
  std::chrono::milliseconds tool_change_timeout{120000};
};

class IppdmeDevice final : public Device {
public:
  IppdmeDevice(boost::asio::any_io_executor executor, IppdmeOptions options, std::shared_ptr<spdlog::logger> log);
  ~IppdmeDevice() override;
  IppdmeDevice(const IppdmeDevice&) = delete;
  IppdmeDevice& operator=(const IppdmeDevice&) = delete;

  DeviceInfo info() const override;
  void open(Handler<void> done) override;
  void close() override;
  void home(Handler<Vec3> done) override;
  void move_to(Vec3 target, double feed_mm_per_min, Handler<Vec3> done) override;
  void probe(Vec3 target, double feed_mm_per_min, Handler<ProbeOutcome> done) override;
  void query_status(Handler<DeviceStatus> done) override;
  void stop() override;
  /// ClearAllErrors; when the link is down, connect and start a session again.
  void clear_alarm(Handler<void> done) override;
  void start_stream(std::function<void(const ArmSample&)> on_sample, Handler<void> ended) override;
  void stop_stream() override;
  /// With options.scanning, until the server refuses a scan (the tool cannot, or it lacks the command).
  bool can_scan_contours() const override;
  /// ScanUnknownHint once a session, then ScanInPlaneEndIsSphere (the file comment).
  void scan_contour(const ContourScanRequest& request, Handler<std::vector<ScanPoint>> done) override;

  /// The server's version as GetDMEVersion gave it ("1.4.3"), or "1.4" when
  /// it answered 0501 (a 1.3 or 1.4 server); empty before open().
  std::string server_version() const;

  struct Impl;

private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace lamina::drivers
