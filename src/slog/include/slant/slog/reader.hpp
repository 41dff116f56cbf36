#pragma once
// Reads a `.slog` recording (specs/slog.md), record by record, and gets past
// damage: on a bad sync, length or crc it notes the byte offset, scans forward
// for the next `REC1` whose crc holds and goes on; a truncated last record is
// noted and dropped. A record whose crc holds is always delivered.
//
// A file is memory-mapped read-only (read whole into memory when it cannot be
// mapped). Do not truncate a file while a Reader has it open. next() copies
// the payload into the caller's Record, whose buffer is reused: no allocation
// per record once it has grown to the largest payload.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "slant/slog/format.hpp"

namespace slant::slog {

struct Record {
  Channel channel = Channel::kEvent;  // may be a channel version 1 does not know
  std::int64_t t_ns = 0;
  std::uint64_t offset = 0;           // byte offset of the record's sync in the file
  std::vector<std::uint8_t> payload;  // reused by next()

  std::string_view text() const {
    return {reinterpret_cast<const char*>(payload.data()), payload.size()};
  }
};

enum class DamageKind : std::uint8_t {
  kBadSync,    // no `REC1` where a record should start
  kBadLength,  // len > 16 MiB, or the record would run past the end of the file
  kBadCrc,     // the record's crc does not hold
  kTruncated,  // the file ends inside a record (header, payload or crc)
  kBadHeader,  // the file header is damaged (only with recover_bad_header)
};
const char* to_string(DamageKind kind);

// One damaged stretch: `skipped_bytes` bytes from `offset` on were passed over
// to reach the next intact record (or the end of the file).
struct Damage {
  std::uint64_t offset = 0;
  std::uint64_t skipped_bytes = 0;
  DamageKind kind = DamageKind::kBadSync;
};
// One line: "<name>: byte <offset>: <kind>, <n> bytes skipped ...".
std::string describe(const Damage& damage, std::string_view name);

struct ReaderCounters {
  std::uint64_t records_ok = 0;
  std::uint64_t damaged_regions = 0;
  std::uint64_t bytes_skipped = 0;
};

struct OpenStatus {
  bool ok = false;
  std::string message;  // why not, naming the file: "<name>: <why>"
};

struct ReaderOptions {
  // With a damaged file header, open() still fails with its message unless
  // this is set; then the header is noted as damage at offset 0 and the
  // records are found by scanning (meta() is empty).
  bool recover_bad_header = false;
};

class Reader {
 public:
  // Damage entries kept for damage(); counters stay exact beyond that.
  static constexpr std::size_t kMaxDamageKept = 4096;

  Reader() = default;
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  OpenStatus open(const std::string& path, const ReaderOptions& options = {});
  // Reads from memory the caller keeps alive and unchanged while reading.
  OpenStatus open_memory(const void* data, std::size_t size, std::string name = "<memory>",
                         const ReaderOptions& options = {});
  void close();

  const std::string& name() const { return name_; }
  bool header_ok() const { return header_ok_; }
  std::uint16_t version() const { return version_; }
  std::string_view meta() const { return meta_; }  // the TOML text, as written
  std::uint64_t size_bytes() const { return size_; }

  // The next intact record; false at the end of the file (or if not open).
  bool next(Record& record);
  // Back to the first record; clears damage and counters.
  void rewind();

  // Damage met so far, in file order (at most kMaxDamageKept entries).
  const std::vector<Damage>& damage() const { return damage_; }
  const ReaderCounters& counters() const { return counters_; }

 private:
  enum class Check : std::uint8_t { kOk, kBadSync, kBadLength, kBadCrc, kTruncated };
  OpenStatus read_header(const ReaderOptions& options);
  Check check_record(std::uint64_t pos, std::uint32_t* payload_len) const;
  std::uint64_t find_next_intact(std::uint64_t from) const;
  void note_damage(std::uint64_t offset, std::uint64_t skipped, DamageKind kind);

  std::string name_;
  const std::uint8_t* data_ = nullptr;
  std::uint64_t size_ = 0;
  void* mapping_ = nullptr;          // mmap'ed file, or null
  std::vector<std::uint8_t> owned_;  // file contents when mmap was not possible
  bool header_ok_ = false;
  std::uint16_t version_ = 0;
  std::string_view meta_;
  std::uint64_t first_record_ = 0;
  std::uint64_t pos_ = 0;
  std::vector<Damage> damage_;
  ReaderCounters counters_;
};

}  // namespace slant::slog
