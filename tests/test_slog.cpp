// .slog recording format (specs/slog.md): writer, reader, damage handling.
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "slant/slog/reader.hpp"
#include "slant/slog/writer.hpp"

#include "counting_new.hpp"  // counts heap allocations (g_allocations)

namespace fs = std::filesystem;
using slant::slog::Channel;
using slant::slog::DamageKind;
using slant::slog::Reader;
using slant::slog::Record;
using slant::slog::Writer;

namespace {

const char* const kMeta =
    "[sensor]\nmodel = \"UTM-30LX\"\n[mount]\nkappa_deg = 12.0\n"
    "lever_arm_m = [0.0, 0.0, 0.0]\nupside_down = false\n";

struct Expected {
  Channel channel;
  std::int64_t t_ns;
  std::vector<std::uint8_t> payload;
  std::uint64_t offset = 0;  // where the writer put it (a file offset, as the reader reports it)
  // The same as an index into the file's bytes in memory (size_t is 32 bits on armhf).
  std::size_t at() const { return static_cast<std::size_t>(offset); }
};

// A fresh directory per test run under the build tree, removed at exit.
struct TempDir {
  fs::path path;
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "slant-test-slog-XXXXXX").string();
    REQUIRE(mkdtemp(pattern.data()) != nullptr);
    path = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path, ignored);
  }
};

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

// Records of every channel with payload sizes from 0 up, in time order.
std::vector<Expected> make_records(int count, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<Expected> records;
  for (int i = 0; i < count; ++i) {
    Expected r;
    r.channel = static_cast<Channel>(1 + i % 5);
    r.t_ns = 1'000'000'000LL * 3600 + i * 12'345'678LL;
    const std::size_t size = i == 0 ? 0 : rng() % 300;
    for (std::size_t k = 0; k < size; ++k) r.payload.push_back(static_cast<std::uint8_t>(rng()));
    records.push_back(std::move(r));
  }
  return records;
}

// Writes the records with the Writer; returns the file bytes, noting offsets.
std::vector<std::uint8_t> write_file(const fs::path& path, std::vector<Expected>& records) {
  Writer writer;
  REQUIRE(writer.open(path.string(), kMeta).ok());
  std::uint64_t offset = slant::slog::kFileHeaderFixedBytes + std::strlen(kMeta) + 4;
  for (auto& r : records) {
    r.offset = offset;
    REQUIRE(writer.append(r.channel, r.t_ns, r.payload.data(), r.payload.size()).ok());
    offset += slant::slog::kRecordOverheadBytes + r.payload.size();
  }
  REQUIRE(writer.close().ok());
  auto bytes = read_bytes(path);
  REQUIRE(bytes.size() == offset);
  return bytes;
}

std::size_t record_size(const Expected& r) {
  return slant::slog::kRecordOverheadBytes + r.payload.size();
}

// Reads everything from memory; checks the records against `expected`
// except those listed in `lost`.
Reader& read_all(Reader& reader, const std::vector<std::uint8_t>& bytes,
                 const std::vector<Expected>& expected, std::vector<std::size_t> lost = {}) {
  auto status = reader.open_memory(bytes.data(), bytes.size(), "mem.slog");
  REQUIRE(status.ok);
  Record record;
  std::size_t i = 0;
  while (reader.next(record)) {
    while (std::find(lost.begin(), lost.end(), i) != lost.end()) ++i;
    REQUIRE(i < expected.size());
    INFO("record " << i);
    CHECK(record.channel == expected[i].channel);
    CHECK(record.t_ns == expected[i].t_ns);
    CHECK(record.offset == expected[i].offset);
    CHECK(record.payload == expected[i].payload);
    ++i;
  }
  while (std::find(lost.begin(), lost.end(), i) != lost.end()) ++i;
  CHECK(i == expected.size());
  CHECK(reader.counters().records_ok == expected.size() - lost.size());
  return reader;
}

}  // namespace

TEST_CASE("slog crc32 is zlib's IEEE crc") {
  CHECK(slant::slog::crc32("123456789", 9) == 0xCBF43926u);
  // Continuing a crc over a split buffer gives the crc of the whole.
  CHECK(slant::slog::crc32("6789", 4, slant::slog::crc32("12345", 5)) == 0xCBF43926u);
  CHECK(slant::slog::crc32("", 0) == 0u);
}

TEST_CASE("slog file layout is byte-exact to the spec") {
  TempDir dir;
  const auto path = dir.path / "layout.slog";
  Writer writer;
  REQUIRE(writer.open(path.string(), "a=1\n").ok());
  REQUIRE(writer.append(Channel::kNavRx, 0x0102030405060708LL, "xyz").ok());
  REQUIRE(writer.close().ok());
  const auto b = read_bytes(path);
  const std::vector<std::uint8_t> header = {'S', 'L', 'A', 'N', 'T', 'L', 'O', 'G', 1, 0, 0, 0,
                                            4,   0,   0,   0,   'a', '=', '1', '\n'};
  REQUIRE(b.size() == header.size() + 4 + 20 + 3 + 4);
  CHECK(std::equal(header.begin(), header.end(), b.begin()));
  const std::uint32_t header_crc = slant::slog::crc32(b.data(), header.size());
  CHECK(b[20] == (header_crc & 0xff));
  CHECK(b[23] == (header_crc >> 24));
  const std::vector<std::uint8_t> record = {'R', 'E', 'C', '1', 3,   0,   0,  0,  8,  7,  6,  5,
                                            4,   3,   2,   1,   3,   0,   0,  0,  'x', 'y', 'z'};
  CHECK(std::equal(record.begin(), record.end(), b.begin() + 24));
  const std::uint32_t crc = slant::slog::crc32(b.data() + 28, record.size() - 4);
  const std::uint32_t stored = static_cast<std::uint32_t>(b[47]) | (b[48] << 8) | (b[49] << 16) |
                               (static_cast<std::uint32_t>(b[50]) << 24);
  CHECK(stored == crc);
}

TEST_CASE("slog round trip of many records of all channels") {
  TempDir dir;
  const auto path = dir.path / "many.slog";
  auto expected = make_records(2000, 1);
  const auto bytes = write_file(path, expected);

  Reader reader;
  auto status = reader.open(path.string());  // from the file (mmap)
  REQUIRE(status.ok);
  CHECK(reader.header_ok());
  CHECK(reader.version() == 1);
  CHECK(reader.meta() == kMeta);
  Record record;
  std::size_t i = 0;
  std::array<int, 6> per_channel{};
  while (reader.next(record)) {
    REQUIRE(i < expected.size());
    CHECK(record.channel == expected[i].channel);
    CHECK(record.t_ns == expected[i].t_ns);
    CHECK(record.payload == expected[i].payload);
    ++per_channel[static_cast<int>(record.channel)];
    ++i;
  }
  CHECK(i == 2000);
  CHECK(per_channel == std::array<int, 6>{0, 400, 400, 400, 400, 400});
  CHECK(reader.counters().records_ok == 2000);
  CHECK(reader.counters().damaged_regions == 0);
  CHECK(reader.counters().bytes_skipped == 0);
  CHECK(reader.damage().empty());

  // rewind gives the same again; from memory likewise
  reader.rewind();
  std::size_t again = 0;
  while (reader.next(record)) ++again;
  CHECK(again == 2000);
  Reader memory;
  read_all(memory, bytes, expected);
  CHECK(memory.damage().empty());
}

TEST_CASE("slog reader reuses the payload buffer") {
  std::vector<Expected> expected = make_records(50, 2);
  TempDir dir;
  const auto bytes = write_file(dir.path / "reuse.slog", expected);
  Reader reader;
  REQUIRE(reader.open_memory(bytes.data(), bytes.size()).ok);
  Record record;
  record.payload.reserve(300);
  const auto* buffer = record.payload.data();
  int n = 0;
  while (reader.next(record)) {
    CHECK(record.payload.data() == buffer);
    ++n;
  }
  CHECK(n == 50);
}

TEST_CASE("slog header-only file has no records and no damage") {
  std::vector<Expected> none;
  TempDir dir;
  const auto bytes = write_file(dir.path / "empty.slog", none);
  Reader reader;
  read_all(reader, bytes, none);
  CHECK(reader.damage().empty());
  CHECK(reader.meta() == kMeta);
}

TEST_CASE("slog bad header is a clear error naming the file") {
  std::vector<Expected> expected = make_records(10, 3);
  TempDir dir;
  const auto path = dir.path / "header.slog";
  auto bytes = write_file(path, expected);

  SECTION("crc error in the meta text") {
    bytes[30] ^= 0x20;
    write_bytes(path, bytes);
    Reader reader;
    auto status = reader.open(path.string());
    CHECK_FALSE(status.ok);
    CHECK(status.message.find(path.string()) == 0);
    CHECK(status.message.find("header crc mismatch") != std::string::npos);
    Record record;
    CHECK_FALSE(reader.next(record));

    // On request the records are still recovered, the header noted as damage.
    Reader recovering;
    slant::slog::ReaderOptions options;
    options.recover_bad_header = true;
    auto recovered = recovering.open(path.string(), options);
    CHECK(recovered.ok);
    CHECK_FALSE(recovering.header_ok());
    CHECK(recovering.meta().empty());
    int n = 0;
    while (recovering.next(record)) CHECK(record.payload == expected[n++].payload);
    CHECK(n == 10);
    REQUIRE(recovering.damage().size() == 1);
    CHECK(recovering.damage()[0].kind == DamageKind::kBadHeader);
    CHECK(recovering.damage()[0].offset == 0);
    CHECK(recovering.damage()[0].skipped_bytes == expected[0].offset);
  }
  SECTION("crc error in the crc itself") {
    bytes[expected[0].at() - 1] ^= 0x01;
    Reader reader;
    auto status = reader.open_memory(bytes.data(), bytes.size(), "x.slog");
    CHECK_FALSE(status.ok);
    CHECK(status.message.find("x.slog: bad header: byte ") == 0);
    CHECK(status.message.find("header crc mismatch") != std::string::npos);
  }
  SECTION("wrong magic") {
    bytes[0] = 'X';
    Reader reader;
    auto status = reader.open_memory(bytes.data(), bytes.size(), "x.slog");
    CHECK_FALSE(status.ok);
    CHECK(status.message ==
          "x.slog: bad header: not a slog recording (byte 0: magic is not SLANTLOG)");
  }
  SECTION("unknown version") {
    bytes[8] = 2;
    Reader reader;
    auto status = reader.open_memory(bytes.data(), bytes.size(), "x.slog");
    CHECK_FALSE(status.ok);
    CHECK(status.message ==
          "x.slog: bad header: byte 8: unsupported version 2 (this reader knows version 1)");
  }
  SECTION("meta_len past the end") {
    bytes[15] = 0x7f;
    Reader reader;
    auto status = reader.open_memory(bytes.data(), bytes.size(), "x.slog");
    CHECK_FALSE(status.ok);
    CHECK(status.message.find("byte 12: meta_len") != std::string::npos);
  }
  SECTION("short and empty files") {
    Reader reader;
    auto status = reader.open_memory(bytes.data(), 10, "x.slog");
    CHECK(status.message == "x.slog: bad header: file too short for a slog header (10 bytes)");
    status = reader.open_memory(bytes.data(), 0, "x.slog");
    CHECK(status.message == "x.slog: bad header: empty file, no slog header");
  }
  SECTION("missing file") {
    Reader reader;
    const auto missing = (dir.path / "nope.slog").string();
    auto status = reader.open(missing);
    CHECK_FALSE(status.ok);
    CHECK(status.message == missing + ": cannot open: No such file or directory");
  }
}

TEST_CASE("slog every bit flip in one record loses only that record") {
  std::vector<Expected> expected = make_records(12, 4);
  TempDir dir;
  const auto clean = write_file(dir.path / "flips.slog", expected);
  // A middle record, the first one (empty payload: 24 bytes) and the last one.
  for (std::size_t k : {std::size_t{6}, std::size_t{0}, std::size_t{1}, std::size_t{11}}) {
    const Expected& victim = expected[k];
    const std::size_t size = record_size(victim);
    for (std::size_t byte = 0; byte < size; ++byte) {
      for (int bit = 0; bit < 8; ++bit) {
        auto bytes = clean;
        bytes[victim.at() + byte] ^= static_cast<std::uint8_t>(1u << bit);
        INFO("record " << k << " byte " << byte << " bit " << bit);
        Reader reader;
        read_all(reader, bytes, expected, {k});
        REQUIRE(reader.damage().size() == 1);
        const auto& damage = reader.damage()[0];
        CHECK(damage.offset == victim.offset);
        CHECK(damage.skipped_bytes == size);
        CHECK(reader.counters().damaged_regions == 1);
        CHECK(reader.counters().bytes_skipped == size);
        // Which check fails follows from where the bit is.
        if (byte < 4) {
          CHECK(damage.kind == DamageKind::kBadSync);
        } else if (byte >= 16 && byte < 20) {
          const bool last = k + 1 == expected.size();
          CHECK((damage.kind == DamageKind::kBadCrc || damage.kind == DamageKind::kBadLength ||
                 (last && damage.kind == DamageKind::kTruncated)));
        } else {
          CHECK(damage.kind == DamageKind::kBadCrc);
        }
      }
    }
  }
}

TEST_CASE("slog length beyond 16 MiB is damage") {
  std::vector<Expected> expected = make_records(5, 5);
  TempDir dir;
  auto bytes = write_file(dir.path / "len.slog", expected);
  bytes[expected[2].at() + 19] = 0x01;  // len += 16 MiB
  Reader reader;
  read_all(reader, bytes, expected, {2});
  REQUIRE(reader.damage().size() == 1);
  CHECK(reader.damage()[0].kind == DamageKind::kBadLength);
  CHECK(reader.damage()[0].offset == expected[2].offset);
  CHECK(slant::slog::describe(reader.damage()[0], "mem.slog") ==
        "mem.slog: byte " + std::to_string(expected[2].offset) +
            ": record length is impossible, " + std::to_string(record_size(expected[2])) +
            " bytes skipped to the next intact record");
}

TEST_CASE("slog truncation at every byte of the last record") {
  std::vector<Expected> expected = make_records(8, 6);
  TempDir dir;
  const auto clean = write_file(dir.path / "trunc.slog", expected);
  const Expected& last = expected.back();
  std::vector<Expected> survivors(expected.begin(), expected.end() - 1);
  for (std::size_t cut = last.at(); cut < clean.size(); ++cut) {
    INFO("cut at " << cut);
    std::vector<std::uint8_t> bytes(clean.begin(), clean.begin() + static_cast<long>(cut));
    Reader reader;
    read_all(reader, bytes, survivors);
    if (cut == last.offset) {
      CHECK(reader.damage().empty());
      continue;
    }
    REQUIRE(reader.damage().size() == 1);
    CHECK(reader.damage()[0].kind == DamageKind::kTruncated);
    CHECK(reader.damage()[0].offset == last.offset);
    CHECK(reader.damage()[0].skipped_bytes == cut - last.offset);
  }
}

TEST_CASE("slog payload holding REC1 is not mistaken for a record") {
  std::vector<Expected> expected = make_records(6, 7);
  // A payload that looks like a record header, and plain REC1 text.
  auto& tricky = expected[3].payload;
  tricky = {'R', 'E', 'C', '1', 3, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 'a', 'b'};
  const std::string text = "...REC1REC1REC";
  tricky.insert(tricky.end(), text.begin(), text.end());
  TempDir dir;
  const auto clean = write_file(dir.path / "rec1.slog", expected);

  Reader intact;
  read_all(intact, clean, expected);
  CHECK(intact.damage().empty());

  // Damage before it: the scan for the next record passes the fake one.
  auto bytes = clean;
  bytes[expected[2].at() + 21] ^= 0x40;
  Reader before;
  read_all(before, bytes, expected, {2});
  REQUIRE(before.damage().size() == 1);
  CHECK(before.damage()[0].skipped_bytes == record_size(expected[2]));

  // Damage to it: the scan passes its inner REC1s and finds record 4.
  bytes = clean;
  bytes[expected[3].at() + 10] ^= 0x01;
  Reader itself;
  read_all(itself, bytes, expected, {3});
  REQUIRE(itself.damage().size() == 1);
  CHECK(itself.damage()[0].offset == expected[3].offset);
  CHECK(itself.damage()[0].skipped_bytes == record_size(expected[3]));
}

TEST_CASE("slog garbage between records is skipped") {
  std::vector<Expected> expected = make_records(10, 8);
  TempDir dir;
  const auto clean = write_file(dir.path / "garbage.slog", expected);
  std::vector<std::uint8_t> garbage = {'R', 'E', 'C', '1', 0xff, 0xff, 0x00, 0x17};
  std::mt19937 rng(9);
  for (int i = 0; i < 200; ++i) garbage.push_back(static_cast<std::uint8_t>(rng()));
  garbage.insert(garbage.end(), {'R', 'E', 'C'});

  auto bytes = clean;
  const auto at = static_cast<long>(expected[4].offset);
  bytes.insert(bytes.begin() + at, garbage.begin(), garbage.end());
  for (std::size_t i = 4; i < expected.size(); ++i) expected[i].offset += garbage.size();
  Reader reader;
  read_all(reader, bytes, expected);
  REQUIRE(reader.damage().size() == 1);
  CHECK(reader.damage()[0].offset == static_cast<std::uint64_t>(at));
  CHECK(reader.damage()[0].skipped_bytes == garbage.size());
  CHECK(reader.counters().bytes_skipped == garbage.size());

  // A single stray byte is skipped just the same.
  bytes = clean;
  bytes.insert(bytes.begin() + at, std::uint8_t{'R'});
  for (std::size_t i = 4; i < expected.size(); ++i) expected[i].offset -= garbage.size() - 1;
  Reader one_byte;
  read_all(one_byte, bytes, expected);
  REQUIRE(one_byte.damage().size() == 1);
  CHECK(one_byte.damage()[0].offset == static_cast<std::uint64_t>(at));
  CHECK(one_byte.damage()[0].skipped_bytes == 1);
  for (std::size_t i = 4; i < expected.size(); ++i) expected[i].offset += garbage.size() - 1;

  // Garbage at the very end: noted, nothing lost.
  auto tail = clean;
  tail.insert(tail.end(), {'x', 'y', 'z'});
  for (std::size_t i = 4; i < expected.size(); ++i) expected[i].offset -= garbage.size();
  Reader tail_reader;
  read_all(tail_reader, tail, expected);
  REQUIRE(tail_reader.damage().size() == 1);
  CHECK(tail_reader.damage()[0].kind == DamageKind::kBadSync);
  CHECK(tail_reader.damage()[0].offset == clean.size());
  CHECK(tail_reader.damage()[0].skipped_bytes == 3);
}

TEST_CASE("slog two damaged stretches are reported separately") {
  std::vector<Expected> expected = make_records(20, 10);
  TempDir dir;
  auto bytes = write_file(dir.path / "two.slog", expected);
  bytes[expected[5].at() + 9] ^= 0x80;
  bytes[expected[6].at() + 0] = 'X';
  bytes[expected[15].at() + 22] ^= 0x02;
  Reader reader;
  read_all(reader, bytes, expected, {5, 6, 15});
  REQUIRE(reader.damage().size() == 2);
  CHECK(reader.damage()[0].offset == expected[5].offset);
  CHECK(reader.damage()[0].skipped_bytes == record_size(expected[5]) + record_size(expected[6]));
  CHECK(reader.damage()[1].offset == expected[15].offset);
  CHECK(reader.counters().damaged_regions == 2);
}

TEST_CASE("slog writer errors are values") {
  TempDir dir;
  Writer writer;
  const auto bad_path = (dir.path / "no-such-dir" / "x.slog").string();
  auto status = writer.open(bad_path, kMeta);
  CHECK(status.error == slant::slog::WriteError::kOpenFailed);
  CHECK(slant::slog::describe(status, bad_path) ==
        bad_path + ": cannot create the recording: No such file or directory");
  CHECK(writer.append(Channel::kEvent, 0, "x").error == slant::slog::WriteError::kNotOpen);

  const auto path = (dir.path / "big.slog").string();
  REQUIRE(writer.open(path, kMeta).ok());
  const auto size_before = fs::file_size(path);
  std::vector<std::uint8_t> huge(slant::slog::kMaxPayloadBytes + 1, 0x55);
  CHECK(writer.append(Channel::kScannerRx, 1, huge.data(), huge.size()).error ==
        slant::slog::WriteError::kPayloadTooLarge);
  CHECK(fs::file_size(path) == size_before);
  // Exactly 16 MiB is allowed.
  CHECK(writer.append(Channel::kScannerRx, 2, huge.data(), huge.size() - 1).ok());
  CHECK(writer.counters().records == 1);
  CHECK(writer.counters().failed_writes == 1);
  CHECK(writer.close().ok());
  CHECK(writer.close().ok());  // idempotent

  Reader reader;
  REQUIRE(reader.open(path).ok);
  Record record;
  REQUIRE(reader.next(record));
  CHECK(record.payload.size() == slant::slog::kMaxPayloadBytes);
  CHECK_FALSE(reader.next(record));
  CHECK(reader.damage().empty());

  slant::slog::WriterOptions exclusive;
  exclusive.exclusive = true;
  status = writer.open(path, kMeta, exclusive);
  CHECK(status.error == slant::slog::WriteError::kOpenFailed);
  CHECK(status.sys_errno == EEXIST);
}

TEST_CASE("slog writer syncs at the configured interval") {
  TempDir dir;
  const auto path = (dir.path / "sync.slog").string();
  slant::slog::WriterOptions every;
  every.sync_interval_ns = 0;
  Writer writer;
  REQUIRE(writer.open(path, kMeta, every).ok());
  CHECK(writer.counters().syncs == 1);  // the header
  for (int i = 0; i < 5; ++i) REQUIRE(writer.append(Channel::kEvent, i, "event").ok());
  CHECK(writer.counters().syncs == 6);
  REQUIRE(writer.close().ok());

  slant::slog::WriterOptions hourly;
  hourly.sync_interval_ns = 3600LL * 1'000'000'000;
  REQUIRE(writer.open(path, kMeta, hourly).ok());
  for (int i = 0; i < 5; ++i) REQUIRE(writer.append(Channel::kEvent, i, "event").ok());
  CHECK(writer.counters().syncs == 1);
  CHECK(writer.sync_if_due().ok());
  CHECK(writer.counters().syncs == 1);
  REQUIRE(writer.flush().ok());
  CHECK(writer.counters().syncs == 2);
  // Written records are in the file before any sync (one write per record).
  REQUIRE(writer.append(Channel::kEvent, 9, "last").ok());
  Reader reader;
  REQUIRE(reader.open(path).ok);
  Record record;
  int n = 0;
  while (reader.next(record)) ++n;
  CHECK(n == 6);
  CHECK(record.text() == "last");
}

TEST_CASE("slog reader reads a file that cannot be mapped (a fifo)") {
  std::vector<Expected> expected = make_records(30, 11);
  TempDir dir;
  const auto bytes = write_file(dir.path / "fifo-src.slog", expected);
  const auto fifo = dir.path / "fifo.slog";
  REQUIRE(mkfifo(fifo.c_str(), 0600) == 0);
  std::thread feeder([&] { write_bytes(fifo, bytes); });
  Reader reader;
  auto status = reader.open(fifo.string());
  feeder.join();
  REQUIRE(status.ok);
  Record record;
  std::size_t n = 0;
  while (reader.next(record)) {
    CHECK(record.payload == expected[n].payload);
    ++n;
  }
  CHECK(n == expected.size());
}

TEST_CASE("slog append and next allocate nothing once warm") {
  TempDir dir;
  const auto path = (dir.path / "alloc.slog").string();
  Writer writer;
  slant::slog::WriterOptions options;
  options.initial_buffer_bytes = 4096;
  REQUIRE(writer.open(path, kMeta, options).ok());
  std::vector<std::uint8_t> payload(3500, 0x5a);
  REQUIRE(writer.append(Channel::kScannerRx, 0, payload.data(), payload.size()).ok());  // warm
  const std::size_t before_append = g_allocations.load();
  bool all_ok = true;
  for (int i = 1; i <= 200; ++i) {
    const std::size_t size = static_cast<std::size_t>(i * 17) % payload.size();
    all_ok = writer.append(static_cast<Channel>(1 + i % 5), i, payload.data(), size).ok() && all_ok;
  }
  const std::size_t append_allocations = g_allocations.load() - before_append;
  CHECK(all_ok);
  CHECK(append_allocations == 0);
  REQUIRE(writer.close().ok());

  Reader reader;
  REQUIRE(reader.open(path).ok);
  Record record;
  REQUIRE(reader.next(record));  // the largest record comes first: warm
  const std::size_t before_next = g_allocations.load();
  int n = 0;
  while (reader.next(record)) ++n;
  const std::size_t next_allocations = g_allocations.load() - before_next;
  CHECK(n == 200);
  CHECK(next_allocations == 0);
}

TEST_CASE("slog random damage never loses an intact record") {
  std::mt19937 rng(20240613);
  std::vector<Expected> expected = make_records(40, 12);
  TempDir dir;
  const auto clean = write_file(dir.path / "random.slog", expected);
  for (int round = 0; round < 300; ++round) {
    // Damage a few records (inside their own bytes only) and put garbage
    // between some others; work from the end so offsets stay valid.
    std::vector<bool> victim(expected.size(), false);
    const int victims = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < victims; ++k) victim[rng() % expected.size()] = true;
    auto bytes = clean;
    for (std::size_t i = expected.size(); i-- > 0;) {
      const auto start = static_cast<long>(expected[i].offset);
      const auto size = static_cast<long>(record_size(expected[i]));
      if (victim[i]) {
        const long at = start + static_cast<long>(rng() % static_cast<unsigned>(size));
        switch (rng() % 4) {
          case 0:  // a bit flip
            bytes[static_cast<std::size_t>(at)] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
            break;
          case 1: {  // bytes inserted inside the record (not before it: that is garbage)
            const long inside =
                start + 1 + static_cast<long>(rng() % static_cast<unsigned>(size - 1));
            bytes.insert(bytes.begin() + inside, 1 + rng() % 9, static_cast<std::uint8_t>(rng()));
            break;
          }
          case 2: {  // bytes lost inside the record (not all of it)
            const long n = std::min<long>(1 + static_cast<long>(rng() % 9), start + size - at);
            if (n >= size) {
              bytes[static_cast<std::size_t>(at)] ^= 0xff;
              break;
            }
            bytes.erase(bytes.begin() + at, bytes.begin() + at + n);
            break;
          }
          default: {  // a fake sync over some of it
            const std::uint8_t fake[4] = {'R', 'E', 'C', '1'};
            bool changed = false;
            for (long j = 0; j < 4 && at + j < start + size; ++j) {
              changed = changed || bytes[static_cast<std::size_t>(at + j)] != fake[j];
              bytes[static_cast<std::size_t>(at + j)] = fake[j];
            }
            if (!changed) bytes[static_cast<std::size_t>(start + 5)] ^= 0x01;  // reserved byte
          }
        }
        // Inserting copies of the byte before the insertion point, or a
        // fake sync over the real one, can leave the record's bytes whole
        // (just shifted): then it is intact and must come out.
        const auto* original = clean.data() + expected[i].offset;
        const auto region_end = std::min<long>(static_cast<long>(bytes.size()), start + size + 10);
        if (std::search(bytes.begin() + start, bytes.begin() + region_end, original,
                        original + size) != bytes.begin() + region_end) {
          victim[i] = false;
        }
      } else if (rng() % 8 == 0) {  // garbage before this record
        std::vector<std::uint8_t> junk(1 + rng() % 40);
        for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
        bytes.insert(bytes.begin() + start, junk.begin(), junk.end());
      }
    }
    // Where each intact record now starts: find its original bytes, in order.
    std::vector<Expected> survivors;
    {
      std::size_t search_from = clean.size() > 0 ? expected[0].at() : 0;
      for (std::size_t i = 0; i < expected.size(); ++i) {
        if (victim[i]) continue;
        const auto* begin = clean.data() + expected[i].at();
        const auto* end = begin + record_size(expected[i]);
        auto it =
            std::search(bytes.begin() + static_cast<long>(search_from), bytes.end(), begin, end);
        REQUIRE(it != bytes.end());
        Expected e = expected[i];
        e.offset = static_cast<std::uint64_t>(it - bytes.begin());
        search_from = e.at() + record_size(e);
        survivors.push_back(e);
      }
    }
    INFO("round " << round);
    Reader reader;
    REQUIRE(reader.open_memory(bytes.data(), bytes.size()).ok);
    Record record;
    std::size_t i = 0;
    bool all_match = true;
    while (reader.next(record)) {
      if (i >= survivors.size() || record.offset != survivors[i].offset ||
          record.payload != survivors[i].payload || record.t_ns != survivors[i].t_ns) {
        all_match = false;
        UNSCOPED_INFO("record " << i << " came out at offset " << record.offset);
        break;
      }
      ++i;
    }
    CHECK(all_match);
    CHECK(i == survivors.size());
    CHECK(reader.counters().damaged_regions >= 1);
    // Every byte is either in a delivered record or in a reported stretch.
    std::uint64_t delivered = 0;
    for (const auto& e : survivors) delivered += record_size(e);
    CHECK(delivered + reader.counters().bytes_skipped == bytes.size() - expected[0].offset);
  }
}
