#include "daemon/journal.hpp"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <type_traits>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "daemon/crc32.hpp"
#include "drivers/errors.hpp"

namespace lamina::daemon {

namespace journal {

namespace {

/// Writes little-endian fields into room the caller has sized (payload_size):
/// one resize per record instead of a push_back per byte.
class Writer {
public:
  explicit Writer(std::uint8_t* at) : at_(at) {}
  void u8(std::uint8_t v) { *at_++ = v; }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) *at_++ = static_cast<std::uint8_t>(v >> (8 * i));
  }
  void u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) *at_++ = static_cast<std::uint8_t>(v >> (8 * i));
  }
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  void vec(const drivers::Vec3& v) { f64(v.x), f64(v.y), f64(v.z); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    if (!s.empty()) std::memcpy(at_, s.data(), s.size());
    at_ += s.size();
  }
  const std::uint8_t* at() const noexcept { return at_; }

private:
  std::uint8_t* at_;
};

/// Bytes encode_payload writes for the record (after the type byte).
std::size_t str_size(const std::string& s) { return 4 + s.size(); }
std::size_t payload_size(const ScanStart& r) { return str_size(r.scan_id) + str_size(r.plan) + 4 + 8 * r.levels.size(); }
std::size_t payload_size(const LevelStart&) { return 4 + 8; }
std::size_t payload_size(const Hit&) { return 4 + 4 + 6 * 8; }
std::size_t payload_size(const LevelEnd&) { return 4 + 4; }
std::size_t payload_size(const Refinement& r) { return 4 + 8 + 3 * 4 + str_size(r.reason); }
std::size_t payload_size(const Fault& r) { return 4 + str_size(r.reason); }
std::size_t payload_size(const Resume&) { return 4; }
std::size_t payload_size(const ScanEnd& r) { return 1 + str_size(r.detail); }
/// Probing: a count, then that many f64 fields in k_probing_fields order
/// (a reader takes the fields it knows and skips the others).
constexpr std::uint32_t k_probing_fields = 7 + k_motion_kinds + 2;
std::size_t payload_size(const Probing&) { return 4 + 8 * k_probing_fields; }

/// Reads a payload; any overrun sets failed() and yields zeros.
class Reader {
public:
  Reader(const std::uint8_t* p, std::size_t n) : p_(p), n_(n) {}
  bool failed() const noexcept { return failed_; }
  bool at_end() const noexcept { return i_ == n_; }
  std::uint8_t u8() { return take(1) ? p_[i_ - 1] : 0; }
  std::uint32_t u32() {
    if (!take(4)) return 0;
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v |= static_cast<std::uint32_t>(p_[i_ - 4 + k]) << (8 * k);
    return v;
  }
  std::uint64_t u64() {
    if (!take(8)) return 0;
    std::uint64_t v = 0;
    for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(p_[i_ - 8 + k]) << (8 * k);
    return v;
  }
  double f64() { return std::bit_cast<double>(u64()); }
  drivers::Vec3 vec() {
    drivers::Vec3 v;
    v.x = f64(), v.y = f64(), v.z = f64();
    return v;
  }
  std::string str() {
    const std::uint32_t size = u32();
    if (failed_ || size > n_ - i_) return failed_ = true, std::string();
    std::string s(reinterpret_cast<const char*>(p_ + i_), size);
    i_ += size;
    return s;
  }

private:
  bool take(std::size_t k) {
    if (failed_ || k > n_ - i_) return failed_ = true, false;
    i_ += k;
    return true;
  }
  const std::uint8_t* p_;
  std::size_t n_, i_ = 0;
  bool failed_ = false;
};

void encode_payload(Writer& w, const ScanStart& r) {
  w.str(r.scan_id), w.str(r.plan);
  w.u32(static_cast<std::uint32_t>(r.levels.size()));
  for (double z : r.levels) w.f64(z);
}
void encode_payload(Writer& w, const LevelStart& r) { w.u32(r.level), w.f64(r.z); }
void encode_payload(Writer& w, const Hit& r) { w.u32(r.level), w.u32(r.sequence), w.vec(r.position), w.vec(r.direction); }
void encode_payload(Writer& w, const LevelEnd& r) { w.u32(r.level), w.u32(r.hits); }
void encode_payload(Writer& w, const Refinement& r) {
  w.u32(r.level), w.f64(r.z), w.u32(r.below), w.u32(r.above), w.u32(r.depth), w.str(r.reason);
}
void encode_payload(Writer& w, const Fault& r) { w.u32(static_cast<std::uint32_t>(r.code)), w.str(r.reason); }
void encode_payload(Writer& w, const Resume& r) { w.u32(r.level); }
void encode_payload(Writer& w, const ScanEnd& r) { w.u8(static_cast<std::uint8_t>(r.outcome)), w.str(r.detail); }
/// The fields of a Probing record in their journal order.
template <class Stats, class Visit>
void probing_fields(Stats& s, Visit visit) {
  visit(s.elapsed_s), visit(s.probe_moves), visit(s.touches), visit(s.misses), visit(s.refused_moves),
      visit(s.guarded_stops), visit(s.short_approaches);
  for (auto& seconds : s.by_kind_s) visit(seconds);
  visit(s.approach_saved_s), visit(s.degenerate_skipped);
}
void encode_payload(Writer& w, const Probing& r) {
  w.u32(k_probing_fields);
  probing_fields(r.stats, [&](const auto& v) { w.f64(static_cast<double>(v)); });
}

bool decode_payload(std::uint8_t type, Reader& in, Record& out) {
  switch (type) {
    case 1: {
      ScanStart r;
      r.scan_id = in.str(), r.plan = in.str();
      const std::uint32_t n = in.u32();
      for (std::uint32_t i = 0; i < n && !in.failed(); ++i) r.levels.push_back(in.f64());
      out = std::move(r);
      break;
    }
    case 2: {
      LevelStart r;
      r.level = in.u32(), r.z = in.f64();
      out = r;
      break;
    }
    case 3: {
      Hit r;
      r.level = in.u32(), r.sequence = in.u32(), r.position = in.vec(), r.direction = in.vec();
      out = r;
      break;
    }
    case 4: {
      LevelEnd r;
      r.level = in.u32(), r.hits = in.u32();
      out = r;
      break;
    }
    case 5: {
      Refinement r;
      r.level = in.u32(), r.z = in.f64(), r.below = in.u32(), r.above = in.u32(), r.depth = in.u32();
      r.reason = in.str();
      out = std::move(r);
      break;
    }
    case 6: {
      Fault r;
      r.code = static_cast<std::int32_t>(in.u32()), r.reason = in.str();
      out = std::move(r);
      break;
    }
    case 7: {
      Resume r;
      r.level = in.u32();
      out = r;
      break;
    }
    case 8: {
      ScanEnd r;
      const std::uint8_t outcome = in.u8();
      if (outcome > 2) return false;
      r.outcome = static_cast<ScanEnd::Outcome>(outcome);
      r.detail = in.str();
      out = std::move(r);
      break;
    }
    case 9: {
      Probing r;
      const std::uint32_t n = in.u32();
      if (in.failed() || n > (k_max_length / 8)) return false;
      std::uint32_t read = 0;
      probing_fields(r.stats, [&](auto& v) {
        if (read++ >= n) return;
        const double x = in.f64();
        if constexpr (std::is_same_v<std::remove_reference_t<decltype(v)>, double>) {
          v = x;
        } else {
          v = x >= 0 && x < 1.8e19 ? static_cast<std::uint64_t>(x) : 0;
        }
      });
      for (; read < n && !in.failed(); ++read) (void)in.f64();
      out = r;
      break;
    }
    default: return false;
  }
  return !in.failed() && in.at_end();
}

std::uint32_t load_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}

}  // namespace

void encode(const Record& record, std::vector<std::uint8_t>& out) {
  const std::size_t start = out.size();
  const std::size_t payload = std::visit([](const auto& r) { return payload_size(r); }, record);
  const auto length = static_cast<std::uint32_t>(1 + payload);
  out.resize(start + k_header_bytes + length);
  std::uint8_t* const frame = out.data() + start;
  Writer w(frame);
  w.u32(length);
  w.u32(0);  // the CRC, below
  w.u8(static_cast<std::uint8_t>(record.index() + 1));
  std::visit([&](const auto& r) { encode_payload(w, r); }, record);
  assert(w.at() == frame + k_header_bytes + length);
  std::uint32_t crc = crc32(frame, 4);
  crc = crc32(frame + k_header_bytes, length, crc);
  for (int i = 0; i < 4; ++i) frame[4 + i] = static_cast<std::uint8_t>(crc >> (8 * i));
}

ParseResult parse(const std::uint8_t* begin, const std::uint8_t* end, Record& out) {
  const auto available = static_cast<std::size_t>(end - begin);
  if (available < k_header_bytes) return {ParseResult::Status::need_more, 0, "torn record header"};
  const std::uint32_t length = load_u32(begin);
  if (length == 0 || length > k_max_length) return {ParseResult::Status::bad, 0, "impossible record length"};
  if (available - k_header_bytes < length) return {ParseResult::Status::need_more, 0, "torn record"};
  std::uint32_t crc = crc32(begin, 4);
  crc = crc32(begin + k_header_bytes, length, crc);
  if (crc != load_u32(begin + 4)) return {ParseResult::Status::bad, 0, "CRC mismatch"};
  Reader in(begin + k_header_bytes + 1, length - 1);
  if (!decode_payload(begin[k_header_bytes], in, out))
    return {ParseResult::Status::bad, 0, "malformed record payload"};
  return {ParseResult::Status::complete, k_header_bytes + length, ""};
}

Scan scan(const std::uint8_t* data, std::size_t size) {
  Scan result;
  const std::size_t magic_bytes = sizeof k_magic;
  if (size > 0 && std::memcmp(data, k_magic, std::min(size, magic_bytes)) != 0) {
    result.bad_magic = true;
    result.dropped_bytes = size;
    result.tail_reason = "not a Lamina journal (bad magic)";
    return result;
  }
  if (size < magic_bytes) {
    result.dropped_bytes = size;
    result.tail_reason = size ? "torn file header" : "";
    return result;
  }
  std::size_t at = magic_bytes;
  while (at < size) {
    Record record;
    const ParseResult r = parse(data + at, data + size, record);
    if (r.status != ParseResult::Status::complete) {
      if (std::all_of(data + at, data + size, [](std::uint8_t b) { return b == 0; })) {
        result.reserved_bytes = size - at;  // the writer's reserve: no record starts with a zero length
        result.valid_bytes = at;
        return result;
      }
      result.tail_reason = r.reason;
      break;
    }
    result.records.push_back(std::move(record));
    at += r.consumed;
  }
  result.valid_bytes = at;
  result.dropped_bytes = size - at;
  return result;
}

}  // namespace journal

FlushPolicy::FlushPolicy(Clock clock, std::chrono::milliseconds max_interval)
    : clock_(std::move(clock)), max_interval_(max_interval) {}

bool FlushPolicy::on_record(bool level_end) {
  const auto now = clock_();
  if (!pending_since_) pending_since_ = now;
  return level_end || now - *pending_since_ >= max_interval_;
}

bool FlushPolicy::on_tick() { return pending_since_ && clock_() - *pending_since_ >= max_interval_; }

namespace {

drivers::Error io_error(const std::string& what, const std::filesystem::path& path, int error) {
  return drivers::make_error(drivers::DeviceError::io,
                             "journal " + path.string() + ": " + what + ": " + std::strerror(error));
}

bool write_all(int fd, const std::uint8_t* data, std::size_t size, int& error) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      error = errno;
      return false;
    }
    data += n, size -= static_cast<std::size_t>(n);
  }
  return true;
}

/// Makes a new file's directory entry durable.
void sync_directory(const std::filesystem::path& file) {
  const auto dir = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    (void)::fsync(fd);
    ::close(fd);
  }
}

}  // namespace

Journal::Journal(int fd, std::filesystem::path path, std::uint64_t bytes, std::shared_ptr<spdlog::logger> log,
                 FlushPolicy policy)
    : fd_(fd), path_(std::move(path)), bytes_(bytes), reserved_(bytes), log_(std::move(log)), policy_(std::move(policy)) {
  buffer_.reserve(256);
}

Journal::~Journal() {
  if (policy_.pending()) (void)sync();
  unmap();
  if (reserved_ > bytes_ && ::ftruncate(fd_, static_cast<off_t>(bytes_)) == 0) (void)::fdatasync(fd_);
  ::close(fd_);
}

namespace {

/// File space is reserved, and mapped, this much at a time: about 16,000
/// hits. Only one window is mapped, so the journal adds at most this much to
/// the process's resident memory however long the scan.
constexpr std::size_t k_window_bytes = 1u << 20;

std::size_t page_size() {
  static const auto size = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  return size;
}

}  // namespace

void Journal::unmap() noexcept {
  if (window_) ::munmap(window_, window_size_);
  window_ = nullptr;
  window_size_ = 0;
}

drivers::Result<void> Journal::map_for(std::size_t size) {
  const std::uint64_t end = bytes_ + size;
  if (window_ && bytes_ >= window_offset_ && end <= window_offset_ + window_size_) return {};
  unmap();
  const std::uint64_t offset = bytes_ / page_size() * page_size();
  const std::size_t length = std::max(k_window_bytes, static_cast<std::size_t>(end - offset));
  if (offset + length > reserved_) {
    // posix_fallocate returns the error instead of setting errno.
    if (const int error = ::posix_fallocate(fd_, static_cast<off_t>(reserved_), static_cast<off_t>(offset + length - reserved_)))
      return io_error("cannot reserve space", path_, error);
    reserved_ = offset + length;
  }
  void* window = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, static_cast<off_t>(offset));
  if (window == MAP_FAILED) return io_error("cannot map", path_, errno);
  window_ = static_cast<std::uint8_t*>(window);
  window_offset_ = offset;
  window_size_ = length;
  return {};
}

drivers::Result<std::unique_ptr<Journal>> Journal::create(const std::filesystem::path& path,
                                                          std::shared_ptr<spdlog::logger> log, FlushPolicy policy) {
  // Read and write: a shared writable mapping needs both.
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return io_error("cannot create", path, errno);
  int error = 0;
  if (!write_all(fd, reinterpret_cast<const std::uint8_t*>(journal::k_magic), sizeof journal::k_magic, error) ||
      ::fsync(fd) != 0) {
    if (!error) error = errno;
    ::close(fd);
    return io_error("cannot write the header", path, error);
  }
  sync_directory(path);
  if (log) log->debug("journal {} created", path.string());
  return std::unique_ptr<Journal>(new Journal(fd, path, sizeof journal::k_magic, std::move(log), std::move(policy)));
}

drivers::Result<journal::Scan> read_journal(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return io_error("cannot open", path, errno ? errno : ENOENT);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return io_error("cannot read", path, errno ? errno : EIO);
  return journal::scan(bytes.data(), bytes.size());
}

drivers::Result<std::unique_ptr<Journal>> Journal::open(const std::filesystem::path& path, Replay& replay,
                                                        std::shared_ptr<spdlog::logger> log, FlushPolicy policy) {
  auto image = read_journal(path);
  if (!image) return image.error();
  journal::Scan& scan = *image;
  if (scan.bad_magic)
    return drivers::make_error(drivers::DeviceError::io,
                               "journal " + path.string() + " is not a Lamina journal; refusing to append to it");
  const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return io_error("cannot open for appending", path, errno);
  std::size_t valid = scan.valid_bytes;
  if (scan.dropped_bytes > 0 || scan.reserved_bytes > 0) {
    if (::ftruncate(fd, static_cast<off_t>(valid)) != 0) {
      const int error = errno;
      ::close(fd);
      return io_error("cannot truncate the torn tail", path, error);
    }
    if (log && scan.dropped_bytes > 0)
      log->warn("journal {}: dropped a torn tail of {} bytes ({}) after {} complete records", path.string(),
                scan.dropped_bytes, scan.tail_reason, scan.records.size());
  }
  int error = 0;
  if (valid < sizeof journal::k_magic) {  // torn during creation: write the header again
    if (::lseek(fd, static_cast<off_t>(valid), SEEK_SET) < 0) {
      error = errno;
      ::close(fd);
      return io_error("cannot seek", path, error);
    }
    if (!write_all(fd, reinterpret_cast<const std::uint8_t*>(journal::k_magic), sizeof journal::k_magic, error)) {
      ::close(fd);
      return io_error("cannot write the header", path, error);
    }
    valid = sizeof journal::k_magic;
  }
  if ((scan.dropped_bytes > 0 || scan.reserved_bytes > 0 || valid != scan.valid_bytes) && ::fsync(fd) != 0) {
    error = errno;
    ::close(fd);
    return io_error("cannot sync", path, error);
  }
  replay.records = std::move(scan.records);
  replay.truncated_bytes = scan.dropped_bytes;
  replay.tail_reason = std::move(scan.tail_reason);
  return std::unique_ptr<Journal>(new Journal(fd, path, valid, std::move(log), std::move(policy)));
}

drivers::Result<void> Journal::append(const journal::Record& record) {
  return append(std::span<const journal::Record>(&record, 1));
}

drivers::Result<void> Journal::append(std::span<const journal::Record> records) { return write(records, false); }

drivers::Result<void> Journal::append_sync_owed(const journal::Record& record) {
  return write(std::span<const journal::Record>(&record, 1), true);
}

drivers::Result<void> Journal::settle() {
  if (!sync_owed_) return {};
  return sync();
}

drivers::Result<void> Journal::write(std::span<const journal::Record> records, bool owe) {
  if (records.empty()) return {};
  // An owed fsync goes first, so nothing written after a level end is on
  // the disk before that level end is.
  if (auto settled = settle(); !settled) return settled;
  buffer_.clear();
  bool boundary = false;
  for (const auto& record : records) {
    journal::encode(record, buffer_);
    boundary = boundary || std::holds_alternative<journal::LevelEnd>(record) ||
               std::holds_alternative<journal::ScanEnd>(record) || std::holds_alternative<journal::Fault>(record);
  }
  // Nothing is copied unless all of it fits: a failure leaves no half record.
  if (auto mapped = map_for(buffer_.size()); !mapped) return mapped.error();
  std::memcpy(window_ + (bytes_ - window_offset_), buffer_.data(), buffer_.size());
  bytes_ += buffer_.size();
  if (policy_.on_record(boundary)) {
    if (!owe) return sync();
    sync_owed_ = true;
  }
  return {};
}

drivers::Result<void> Journal::tick() {
  if (sync_owed_ || policy_.on_tick()) return sync();
  return {};
}

drivers::Result<void> Journal::sync() {
  if (::fdatasync(fd_) != 0) return io_error("cannot sync", path_, errno);
  ++syncs_;
  sync_owed_ = false;
  policy_.synced();
  return {};
}

}  // namespace lamina::daemon
