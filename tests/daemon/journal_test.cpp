#include "daemon/journal.hpp"
#include "daemon/crc32.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <span>

#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

namespace lamina::daemon {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

/// A scratch folder removed at the end of the test.
struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() /
           ("lamina_journal_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

/// A clock the test moves by hand.
struct FakeClock {
  std::chrono::steady_clock::time_point now{};
  FlushPolicy::Clock fn() {
    return [this] { return now; };
  }
};

std::vector<journal::Record> sample_records() {
  std::vector<journal::Record> records;
  records.push_back(journal::ScanStart{"scan-1", R"({"strategy":"contour-follow"})", {1.0, 3.0, 5.0}});
  records.push_back(journal::LevelStart{0, 1.0});
  for (std::uint32_t i = 0; i < 5; ++i)
    records.push_back(journal::Hit{0, i, {150.0 + i, 120.5, 1.0}, {0, 1, 0}});
  records.push_back(journal::LevelEnd{0, 5});
  records.push_back(journal::Refinement{7, 2.0, 0, 1, 1, "slab 0-1 ambiguous"});
  records.push_back(journal::Fault{5, "ALARM:1 hard limit"});
  records.push_back(journal::Resume{1});
  ProbingStats stats;
  stats.elapsed_s = 46639.5, stats.probe_moves = 4961, stats.touches = 4553, stats.misses = 408;
  stats.refused_moves = 2, stats.guarded_stops = 17, stats.short_approaches = 4000, stats.degenerate_skipped = 1;
  stats.approach_saved_s = 3210.25;
  for (std::size_t k = 0; k < k_motion_kinds; ++k) stats.by_kind_s[k] = 100.0 * static_cast<double>(k + 1) + 0.5;
  records.push_back(journal::Probing{stats});
  records.push_back(journal::ScanEnd{journal::ScanEnd::Outcome::done, ""});
  return records;
}

std::vector<std::uint8_t> image_of(const std::vector<journal::Record>& records, std::vector<std::size_t>* ends) {
  std::vector<std::uint8_t> bytes(std::begin(journal::k_magic), std::end(journal::k_magic));
  for (const auto& r : records) {
    journal::encode(r, bytes);
    if (ends) ends->push_back(bytes.size());
  }
  return bytes;
}

void write_file(const fs::path& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

TEST(JournalRecord, EveryRecordTypeRoundTrips) {
  for (const auto& record : sample_records()) {
    std::vector<std::uint8_t> bytes;
    journal::encode(record, bytes);
    journal::Record back;
    const auto r = journal::parse(bytes.data(), bytes.data() + bytes.size(), back);
    ASSERT_EQ(r.status, journal::ParseResult::Status::complete);
    EXPECT_EQ(r.consumed, bytes.size());
    EXPECT_EQ(back, record);
  }
}

TEST(JournalRecord, ProbingTotalsKeepTheFieldsAReaderKnowsAndSkipTheRest) {
  // A newer writer's record, with one more field than this reader knows.
  ProbingStats stats;
  stats.touches = 12, stats.elapsed_s = 34.5, stats.degenerate_skipped = 3;
  std::vector<std::uint8_t> bytes;
  journal::encode(journal::Probing{stats}, bytes);
  ASSERT_EQ(bytes[8], 9);  // Probing is type 9: length, crc, type, then a field count
  const std::uint32_t count = bytes[9] | bytes[10] << 8 | bytes[11] << 16 | bytes[12] << 24;
  EXPECT_EQ(bytes.size(), 8u + 1u + 4u + 8u * count);
  const std::uint32_t more = count + 1;
  for (int i = 0; i < 4; ++i) bytes[9 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(more >> (8 * i));
  for (int i = 0; i < 8; ++i) bytes.push_back(i == 7 ? 0x40 : 0);  // 2.0
  const auto length = static_cast<std::uint32_t>(bytes.size() - 8);
  for (int i = 0; i < 4; ++i) bytes[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(length >> (8 * i));
  std::uint32_t crc = crc32(bytes.data(), 4);
  crc = crc32(bytes.data() + 8, length, crc);
  for (int i = 0; i < 4; ++i) bytes[4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(crc >> (8 * i));
  journal::Record back;
  ASSERT_EQ(journal::parse(bytes.data(), bytes.data() + bytes.size(), back).status,
            journal::ParseResult::Status::complete);
  EXPECT_EQ(std::get<journal::Probing>(back).stats, stats);
}

TEST(JournalRecord, ParserIsIncremental) {
  std::vector<std::uint8_t> bytes;
  journal::encode(journal::Hit{3, 9, {1, 2, 3}, {0, 0, -1}}, bytes);
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    journal::Record out;
    EXPECT_EQ(journal::parse(bytes.data(), bytes.data() + n, out).status, journal::ParseResult::Status::need_more);
  }
}

TEST(JournalRecord, FramingMatchesTheDocumentedLayout) {
  std::vector<std::uint8_t> bytes;
  journal::encode(journal::LevelEnd{2, 7}, bytes);
  ASSERT_EQ(bytes.size(), 8u + 1u + 8u);           // length, crc, type, two u32
  EXPECT_EQ(bytes[0], 9);                          // length = type + payload, little-endian
  EXPECT_EQ(bytes[1] | bytes[2] | bytes[3], 0);
  EXPECT_EQ(bytes[8], 4);                          // LevelEnd is type 4
  EXPECT_EQ(bytes[9], 2);                          // level id
}

TEST(Journal, AppendedRecordsAreReplayedInOrder) {
  TempDir dir;
  const auto path = dir.path / "scan.journal";
  const auto records = sample_records();
  {
    auto journal = Journal::create(path, nullptr);
    ASSERT_TRUE(journal) << journal.error().message;
    for (const auto& r : records) ASSERT_TRUE((*journal)->append(r));
  }
  Replay replay;
  auto reopened = Journal::open(path, replay, nullptr);
  ASSERT_TRUE(reopened) << reopened.error().message;
  EXPECT_EQ(replay.records, records);
  EXPECT_EQ(replay.truncated_bytes, 0u);
}

TEST(Journal, ARecordIsInTheFileAsSoonAsAppendReturns) {
  TempDir dir;
  const auto path = dir.path / "scan.journal";
  FakeClock clock;  // never advances: no time-based sync
  auto journal = Journal::create(path, nullptr, FlushPolicy(clock.fn()));
  ASSERT_TRUE(journal);
  const journal::Hit hit{0, 0, {10, 20, 30}, {1, 0, 0}};
  ASSERT_TRUE((*journal)->append(hit));
  const auto syncs_before = (*journal)->syncs();
  // Read through another handle, as a restarted process after kill -9 would.
  auto image = read_journal(path);
  ASSERT_TRUE(image);
  ASSERT_EQ(image->records.size(), 1u);
  EXPECT_EQ(image->records[0], journal::Record(hit));
  EXPECT_EQ((*journal)->syncs(), syncs_before);  // written, not yet synced
}

// The journal reserves file space ahead and maps it: a process killed before
// it closes the journal leaves every appended record, then zeros. Replay keeps
// all the records and cuts the zeros without calling them damage.
TEST(Journal, AKilledWriterLeavesEveryRecordAndOnlyReservedZerosAfterThem) {
  TempDir dir;
  const auto path = dir.path / "killed.journal";
  std::vector<journal::Record> records;
  for (std::uint32_t i = 0; i < 40000; ++i)  // > 2 MB: records cross the mapping windows
    records.push_back(journal::Hit{i / 1000, i % 1000, {i * 0.5, 1, 2}, {0, 0, 1}});
  records.push_back(journal::ScanStart{"big", std::string(3u << 20, 'p'), {1, 2}});  // bigger than a window
  records.push_back(journal::LevelEnd{39, 1000});
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    FakeClock clock;
    auto journal = Journal::create(path, nullptr, FlushPolicy(clock.fn()));
    if (!journal) ::_exit(2);
    for (const auto& r : records)
      if (!(*journal)->append(r)) ::_exit(3);
    ::_exit(0);  // as kill -9 would: no destructor, nothing closed, nothing cut
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);
  auto image = read_journal(path);
  ASSERT_TRUE(image);
  EXPECT_EQ(image->records, records);
  EXPECT_EQ(image->dropped_bytes, 0u);
  EXPECT_GT(image->reserved_bytes, 0u);
  EXPECT_EQ(image->valid_bytes + image->reserved_bytes, fs::file_size(path));
  Replay replay;
  {
    auto journal = Journal::open(path, replay, nullptr);
    ASSERT_TRUE(journal) << journal.error().message;
    EXPECT_EQ(replay.records, records);
    EXPECT_EQ(replay.truncated_bytes, 0u);
    EXPECT_EQ(fs::file_size(path), image->valid_bytes);
    ASSERT_TRUE((*journal)->append(journal::Resume{39}));
  }
  // Closed normally: the reserve is cut, the file ends with the last record.
  image = read_journal(path);
  ASSERT_TRUE(image);
  EXPECT_EQ(image->records.size(), records.size() + 1);
  EXPECT_EQ(image->reserved_bytes, 0u);
  EXPECT_EQ(image->valid_bytes, fs::file_size(path));
}

TEST(Journal, CreateRefusesAnExistingFileAndOpenRefusesANonJournal) {
  TempDir dir;
  const auto path = dir.path / "scan.journal";
  ASSERT_TRUE(Journal::create(path, nullptr));
  EXPECT_FALSE(Journal::create(path, nullptr));
  const auto other = dir.path / "notes.txt";
  const std::string text = "hello, these are not records";
  write_file(other, reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
  Replay replay;
  EXPECT_FALSE(Journal::open(other, replay, nullptr));
  EXPECT_EQ(fs::file_size(other), text.size());  // left untouched
  EXPECT_FALSE(Journal::open(dir.path / "absent", replay, nullptr));
}

// Cut the file at every byte offset: replay keeps exactly the records that are
// complete, truncates the rest, and the journal takes new records after them.
TEST(Journal, TruncationAtEveryOffsetKeepsEveryCompleteRecord) {
  TempDir dir;
  const auto records = sample_records();
  std::vector<std::size_t> ends;
  const auto image = image_of(records, &ends);
  const auto path = dir.path / "cut.journal";
  for (std::size_t cut = 0; cut <= image.size(); ++cut) {
    write_file(path, image.data(), cut);
    std::size_t complete = 0;
    while (complete < ends.size() && ends[complete] <= cut) ++complete;
    const std::size_t valid = complete ? ends[complete - 1] : std::min<std::size_t>(cut, 8) == 8 ? 8 : 0;
    Replay replay;
    {
      auto journal = Journal::open(path, replay, nullptr);
      ASSERT_TRUE(journal) << "cut " << cut << ": " << journal.error().message;
      ASSERT_EQ(replay.records.size(), complete) << "cut " << cut;
      EXPECT_TRUE(std::equal(replay.records.begin(), replay.records.end(), records.begin())) << "cut " << cut;
      EXPECT_EQ(replay.truncated_bytes, cut - valid) << "cut " << cut;
      EXPECT_EQ(fs::file_size(path), std::max<std::size_t>(valid, 8)) << "cut " << cut;
      ASSERT_TRUE((*journal)->append(journal::Resume{42}));
    }
    Replay again;
    ASSERT_TRUE(Journal::open(path, again, nullptr));
    ASSERT_EQ(again.records.size(), complete + 1) << "cut " << cut;
    EXPECT_EQ(again.records.back(), journal::Record(journal::Resume{42}));
    EXPECT_EQ(again.truncated_bytes, 0u);
  }
}

// Damage one byte at every offset: replay stops at the damaged record, keeps
// every record before it, and never crashes.
TEST(Journal, CorruptionAtEveryOffsetStopsAtTheDamagedRecord) {
  const auto records = sample_records();
  std::vector<std::size_t> ends;
  const auto image = image_of(records, &ends);
  for (std::size_t at = 0; at < image.size(); ++at) {
    for (const std::uint8_t mask : {std::uint8_t{0x01}, std::uint8_t{0x80}, std::uint8_t{0xFF}}) {
      auto damaged = image;
      damaged[at] ^= mask;
      const auto scan = journal::scan(damaged.data(), damaged.size());
      if (at < 8) {
        EXPECT_TRUE(scan.bad_magic) << "offset " << at;
        EXPECT_TRUE(scan.records.empty());
        continue;
      }
      std::size_t record = 0;
      while (ends[record] <= at) ++record;  // the record holding the damaged byte
      ASSERT_EQ(scan.records.size(), record) << "offset " << at << " mask " << int(mask);
      EXPECT_TRUE(std::equal(scan.records.begin(), scan.records.end(), records.begin()));
      EXPECT_EQ(scan.valid_bytes, record ? ends[record - 1] : 8u);
      EXPECT_EQ(scan.valid_bytes + scan.dropped_bytes, damaged.size());
      EXPECT_FALSE(scan.tail_reason.empty());
    }
  }
}

TEST(Journal, RandomGarbageAfterRecordsIsDropped) {
  TempDir dir;
  const auto records = sample_records();
  auto image = image_of(records, nullptr);
  const std::size_t valid = image.size();
  std::mt19937 random(7);
  for (int i = 0; i < 300; ++i) image.push_back(static_cast<std::uint8_t>(random()));
  const auto path = dir.path / "garbage.journal";
  write_file(path, image.data(), image.size());
  Replay replay;
  ASSERT_TRUE(Journal::open(path, replay, nullptr));
  EXPECT_EQ(replay.records, records);
  EXPECT_EQ(replay.truncated_bytes, 300u);
  EXPECT_EQ(fs::file_size(path), valid);
}

TEST(FlushPolicy, SyncsAtLevelEndAndWhenTheOldestPendingRecordIs250msOld) {
  FakeClock clock;
  FlushPolicy policy(clock.fn());
  EXPECT_FALSE(policy.on_tick());               // nothing pending
  EXPECT_FALSE(policy.on_record(false));        // t = 0: first pending record
  clock.now += 100ms;
  EXPECT_FALSE(policy.on_record(false));
  clock.now += 149ms;
  EXPECT_FALSE(policy.on_tick());               // 249 ms
  clock.now += 1ms;
  EXPECT_TRUE(policy.on_tick());                // 250 ms
  EXPECT_TRUE(policy.on_record(false));
  policy.synced();
  EXPECT_FALSE(policy.pending());
  clock.now += 10s;
  EXPECT_FALSE(policy.on_tick());               // idle: nothing to sync
  EXPECT_FALSE(policy.on_record(false));        // the clock restarts at the first new record
  clock.now += 1ms;
  EXPECT_TRUE(policy.on_record(true));          // a level end always syncs
}

TEST(Journal, SyncsEvery250msWhileHitsArriveAndAtEachLevelEnd) {
  TempDir dir;
  FakeClock clock;
  auto journal = Journal::create(dir.path / "timed.journal", nullptr, FlushPolicy(clock.fn()));
  ASSERT_TRUE(journal);
  Journal& j = **journal;
  // 100 hits, 10 ms apart: 990 ms of hits -> synced at 250, 500, 750 ms.
  for (std::uint32_t i = 0; i < 100; ++i) {
    ASSERT_TRUE(j.append(journal::Hit{0, i, {double(i), 0, 0}, {1, 0, 0}}));
    clock.now += 10ms;
  }
  EXPECT_EQ(j.syncs(), 3u);
  ASSERT_TRUE(j.append(journal::LevelEnd{0, 100}));
  EXPECT_EQ(j.syncs(), 4u);
  ASSERT_TRUE(j.append(journal::Hit{1, 0, {0, 0, 0}, {1, 0, 0}}));
  ASSERT_TRUE(j.tick());
  EXPECT_EQ(j.syncs(), 4u);
  clock.now += 250ms;
  ASSERT_TRUE(j.tick());  // hits stopped: the timer still syncs the last one in time
  EXPECT_EQ(j.syncs(), 5u);
}

TEST(Journal, ABurstOfRecordsIsWrittenTogetherAndSyncedWhenItEndsALevel) {
  TempDir dir;
  FakeClock clock;
  const auto path = dir.path / "burst.journal";
  auto journal = Journal::create(path, nullptr, FlushPolicy(clock.fn()));
  ASSERT_TRUE(journal);
  const std::vector<journal::Record> hits{journal::Hit{0, 0, {1, 0, 0}, {}}, journal::Hit{0, 1, {2, 0, 0}, {}}};
  ASSERT_TRUE((*journal)->append(std::span<const journal::Record>(hits)));
  EXPECT_EQ((*journal)->syncs(), 0u);
  const std::vector<journal::Record> last{journal::Hit{0, 2, {3, 0, 0}, {}}, journal::LevelEnd{0, 3}};
  ASSERT_TRUE((*journal)->append(std::span<const journal::Record>(last)));
  EXPECT_EQ((*journal)->syncs(), 1u);
  auto image = read_journal(path);
  ASSERT_TRUE(image);
  ASSERT_EQ(image->records.size(), 4u);
  EXPECT_EQ(image->records[3], journal::Record(journal::LevelEnd{0, 3}));
}

TEST(Journal, ALevelEndsFsyncCanBeOwedUntilItsMeshIsOutButNeverPastTheNextRecord) {
  TempDir dir;
  FakeClock clock;
  const auto path = dir.path / "owed.journal";
  auto journal = Journal::create(path, nullptr, FlushPolicy(clock.fn()));
  ASSERT_TRUE(journal);
  Journal& j = **journal;
  ASSERT_TRUE(j.append(journal::Hit{0, 0, {1, 0, 0}, {}}));
  ASSERT_TRUE(j.append_sync_owed(journal::LevelEnd{0, 1}));
  EXPECT_EQ(j.syncs(), 0u);
  EXPECT_TRUE(j.sync_owed());
  {  // in the file already: a kill -9 now loses nothing
    auto image = read_journal(path);
    ASSERT_TRUE(image);
    ASSERT_EQ(image->records.size(), 2u);
    EXPECT_EQ(image->records[1], journal::Record(journal::LevelEnd{0, 1}));
  }
  ASSERT_TRUE(j.settle());
  EXPECT_EQ(j.syncs(), 1u);
  EXPECT_FALSE(j.sync_owed());
  ASSERT_TRUE(j.settle());  // nothing owed: no second fsync
  EXPECT_EQ(j.syncs(), 1u);

  // Not settled: the next record syncs the level end before it is written.
  ASSERT_TRUE(j.append_sync_owed(journal::LevelEnd{1, 0}));
  EXPECT_EQ(j.syncs(), 1u);
  ASSERT_TRUE(j.append(journal::LevelStart{2, 3.0}));
  EXPECT_EQ(j.syncs(), 2u);
  EXPECT_FALSE(j.sync_owed());
  // ... and so does the timer, however little time has passed.
  ASSERT_TRUE(j.append_sync_owed(journal::LevelEnd{2, 0}));
  ASSERT_TRUE(j.tick());
  EXPECT_EQ(j.syncs(), 3u);
  // A hit owes nothing: append_sync_owed defers only a sync the policy asks for.
  ASSERT_TRUE(j.append_sync_owed(journal::Hit{3, 0, {0, 0, 0}, {}}));
  EXPECT_FALSE(j.sync_owed());
  EXPECT_EQ(j.syncs(), 3u);
}

TEST(Journal, AJournalClosedWithAnFsyncOwedReopensWhole) {
  TempDir dir;
  const auto path = dir.path / "owed_close.journal";
  std::uint64_t syncs = 0;
  {
    auto journal = Journal::create(path, nullptr);
    ASSERT_TRUE(journal);
    ASSERT_TRUE((*journal)->append_sync_owed(journal::LevelEnd{0, 0}));
    syncs = (*journal)->syncs();
    EXPECT_TRUE((*journal)->sync_owed());
  }
  EXPECT_EQ(syncs, 0u);
  Replay replay;
  auto reopened = Journal::open(path, replay, nullptr);
  ASSERT_TRUE(reopened);
  ASSERT_EQ(replay.records.size(), 1u);
  EXPECT_EQ(replay.truncated_bytes, 0u);
}

}  // namespace
}  // namespace lamina::daemon
