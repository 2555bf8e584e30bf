#pragma once
// The scan journal (docs/ARCHITECTURE.md; the rules: DESIGN.md section 5): an append-only file of records, each
// framed with its length and a CRC-32, so that after a crash (kill -9, power
// loss) the scan resumes with no accepted hit lost.
//
//   file   := magic record*                     magic = "LAMJRNL1"
//   record := length:u32  crc:u32  type:u8  payload[length - 1]
//             crc = crc32(length bytes, type, payload); integers little-endian,
//             doubles as IEEE-754 bits, strings as u32 size + bytes.
//
// A hit is in the file before it is used: append() copies the record into a
// shared mapping of the file, i.e. into the kernel's page cache, so it
// survives the process (kill -9) the moment append() returns, without a
// write(2) per hit (that system call was half the cost of a hit). The file is
// fsynced at each level end and at least every 250 ms while records arrive
// (FlushPolicy); that is what makes it survive a power loss. A level end may
// leave its fsync owed (append_sync_owed) so that the level's mesh revision is
// published first; the owed fsync then runs at the next append(), tick() or
// settle(), i.e. before the stylus moves on to another level.
//
// The writer reserves the file ahead in steps (posix_fallocate, so a full
// disk is an error at append, not a SIGBUS) and maps one window of it at a
// time; the reserved tail is zeros until written, and is cut off when the
// journal closes. Replay reads records until the first torn or corrupt one,
// truncates that tail and reports how many bytes it dropped; a tail of zeros
// is the writer's reserve (a kill left it), not damage, and is cut silently.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include <spdlog/logger.h>

#include "daemon/probing_stats.hpp"
#include "drivers/device.hpp"
#include "drivers/result.hpp"

namespace lamina::daemon {

namespace journal {

/// A scan began: its id and the plan (the planner's own text, e.g. JSON) and levels.
struct ScanStart {
  std::string scan_id;
  std::string plan;
  std::vector<double> levels;   ///< level coordinates along the sweep normal, mm
  friend bool operator==(const ScanStart&, const ScanStart&) = default;
};
struct LevelStart {
  std::uint32_t level = 0;      ///< the planner's level id
  double z = 0;
  friend bool operator==(const LevelStart&, const LevelStart&) = default;
};
/// One accepted touch: the stylus ball centre and the probing direction.
struct Hit {
  std::uint32_t level = 0;
  std::uint32_t sequence = 0;   ///< order of the hit within its level
  drivers::Vec3 position;       ///< ball centre, machine mm
  drivers::Vec3 direction;      ///< unit direction of the probe move that touched
  friend bool operator==(const Hit&, const Hit&) = default;
};
struct LevelEnd {
  std::uint32_t level = 0;
  std::uint32_t hits = 0;       ///< hits accepted on this level
  friend bool operator==(const LevelEnd&, const LevelEnd&) = default;
};
/// A level inserted midway between two levels (adaptive refinement).
struct Refinement {
  std::uint32_t level = 0;      ///< id of the new level
  double z = 0;
  std::uint32_t below = 0, above = 0;  ///< ids of the levels it splits
  std::uint32_t depth = 0;
  std::string reason;
  friend bool operator==(const Refinement&, const Refinement&) = default;
};
struct Fault {
  std::int32_t code = 0;        ///< drivers::DeviceError value, 0 when not a device error
  std::string reason;
  friend bool operator==(const Fault&, const Fault&) = default;
};
/// The operator cleared a fault and the scan goes on.
struct Resume {
  std::uint32_t level = 0;      ///< the level re-probed from its start
  friend bool operator==(const Resume&, const Resume&) = default;
};
struct ScanEnd {
  enum class Outcome : std::uint8_t { done = 0, aborted = 1, fault = 2 };
  Outcome outcome = Outcome::done;
  std::string detail;
  friend bool operator==(const ScanEnd&, const ScanEnd&) = default;
};

/// The scan's probing totals so far (all its processes): at each level end,
/// a fault and a shutdown, so a resumed scan's report adds up. The newest
/// one counts; what a process spent after it and before a kill -9 is lost.
struct Probing {
  ProbingStats stats;
  friend bool operator==(const Probing&, const Probing&) = default;
};

using Record = std::variant<ScanStart, LevelStart, Hit, LevelEnd, Refinement, Fault, Resume, ScanEnd, Probing>;

inline constexpr char k_magic[8] = {'L', 'A', 'M', 'J', 'R', 'N', 'L', '1'};
inline constexpr std::size_t k_header_bytes = 8;      ///< length + crc
inline constexpr std::uint32_t k_max_length = 16u << 20;  ///< longer lengths are corrupt by definition

/// Appends the framed record to `out`.
void encode(const Record& record, std::vector<std::uint8_t>& out);

/// Incremental record parser (the shape of Asio's request_parser).
struct ParseResult {
  enum class Status { complete, need_more, bad };
  Status status = Status::need_more;
  std::size_t consumed = 0;     ///< bytes of the record when complete
  const char* reason = "";      ///< why it is bad
};
ParseResult parse(const std::uint8_t* begin, const std::uint8_t* end, Record& out);

/// What a byte image of a journal holds.
struct Scan {
  std::vector<Record> records;
  std::size_t valid_bytes = 0;   ///< magic plus every complete record
  std::size_t dropped_bytes = 0; ///< torn or corrupt tail after them
  std::size_t reserved_bytes = 0;///< zeros after them: space the writer had reserved
  std::string tail_reason;       ///< why the tail was dropped, "" when none
  bool bad_magic = false;        ///< not a journal at all: nothing is valid
};
Scan scan(const std::uint8_t* data, std::size_t size);

}  // namespace journal

/// When to fsync: at every level end, and as soon as the oldest record not
/// yet synced is `max_interval` old (checked on each append and on tick()).
class FlushPolicy {
public:
  using Clock = std::function<std::chrono::steady_clock::time_point()>;
  explicit FlushPolicy(Clock clock = [] { return std::chrono::steady_clock::now(); },
                       std::chrono::milliseconds max_interval = std::chrono::milliseconds(250));

  /// A record was written; true when the journal must be synced now.
  bool on_record(bool level_end);
  /// Time passed without records; true when the pending ones are due.
  bool on_tick();
  /// The journal was synced.
  void synced() noexcept { pending_since_.reset(); }
  bool pending() const noexcept { return pending_since_.has_value(); }
  std::chrono::milliseconds max_interval() const noexcept { return max_interval_; }

private:
  Clock clock_;
  std::chrono::milliseconds max_interval_;
  std::optional<std::chrono::steady_clock::time_point> pending_since_;
};

/// The result of opening an existing journal.
struct Replay {
  std::vector<journal::Record> records;
  std::size_t truncated_bytes = 0;  ///< torn/corrupt tail removed from the file
  std::string tail_reason;
};

/// An open journal file, appended to by the scan thread.
class Journal {
public:
  /// Creates a new journal (fails if `path` exists).
  static drivers::Result<std::unique_ptr<Journal>> create(const std::filesystem::path& path,
                                                          std::shared_ptr<spdlog::logger> log,
                                                          FlushPolicy policy = FlushPolicy());
  /// Opens an existing journal: replays it, truncates a torn tail, and
  /// positions for appending. `replay` receives the complete records.
  static drivers::Result<std::unique_ptr<Journal>> open(const std::filesystem::path& path, Replay& replay,
                                                        std::shared_ptr<spdlog::logger> log,
                                                        FlushPolicy policy = FlushPolicy());
  ~Journal();
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  /// Puts the record into the file (it survives the process once this
  /// returns), fsyncing as the policy says (always after a LevelEnd or ScanEnd).
  drivers::Result<void> append(const journal::Record& record);
  /// Puts several records into the file together: for hits that arrive
  /// together (an arm's burst). All are in the file when this returns.
  drivers::Result<void> append(std::span<const journal::Record> records);
  /// Like append(), but the fsync a LevelEnd calls for is owed rather than
  /// done: it runs first thing in the next append(), tick() or settle(). The
  /// record is in the file (it survives kill -9) when this returns. For the
  /// scan session, which publishes the level's mesh and then settles, so the
  /// disk's latency is not in the time from a level's last hit to its mesh.
  drivers::Result<void> append_sync_owed(const journal::Record& record);
  /// Performs an owed fsync now, if any.
  drivers::Result<void> settle();
  bool sync_owed() const noexcept { return sync_owed_; }
  /// Syncs pending records when they are due; call it from a timer.
  drivers::Result<void> tick();
  /// fsync now.
  drivers::Result<void> sync();

  const std::filesystem::path& path() const noexcept { return path_; }
  std::uint64_t bytes() const noexcept { return bytes_; }  ///< records written, the reserve not counted
  std::uint64_t syncs() const noexcept { return syncs_; }

private:
  Journal(int fd, std::filesystem::path path, std::uint64_t bytes, std::shared_ptr<spdlog::logger> log,
          FlushPolicy policy);
  /// Maps a window of the file that holds [bytes_, bytes_ + size), reserving
  /// file space first when the file is shorter.
  drivers::Result<void> map_for(std::size_t size);
  /// append() and append_sync_owed(): `owe` leaves a due fsync to settle().
  drivers::Result<void> write(std::span<const journal::Record> records, bool owe);
  void unmap() noexcept;

  int fd_;
  std::filesystem::path path_;
  std::uint64_t bytes_;
  std::uint64_t reserved_;           ///< file size: bytes_ plus zeros reserved ahead
  std::uint8_t* window_ = nullptr;   ///< mapping of the file from window_offset_
  std::uint64_t window_offset_ = 0;  ///< page aligned
  std::size_t window_size_ = 0;
  std::uint64_t syncs_ = 0;
  bool sync_owed_ = false;           ///< a LevelEnd's fsync is still to do
  std::shared_ptr<spdlog::logger> log_;
  FlushPolicy policy_;
  std::vector<std::uint8_t> buffer_;
};

/// Reads and checks a journal without changing it.
drivers::Result<journal::Scan> read_journal(const std::filesystem::path& path);

}  // namespace lamina::daemon
