#pragma once
// Appends records to a `.slog` recording (specs/slog.md).
//
// Each record goes to the kernel with one write() of header + payload + crc,
// assembled in a reusable buffer, so a crash of the process loses nothing that
// append() reported written, and a reader never sees half a record from a
// healthy writer. Durability against a power cut comes from fdatasync(), done
// by append() once `sync_interval_ns` has passed since the last one (default
// 1 s, as the spec requires), by sync_if_due() when the caller is idle, and by
// flush()/close().
//
// fdatasync() blocks on the disk: call append() from the recording thread, not
// from a hard real-time loop. Not thread-safe. Errors are values; append()
// neither throws nor allocates once the buffer has grown to the largest record.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "slant/slog/format.hpp"

namespace slant::slog {

enum class WriteError : std::uint8_t {
  kNone = 0,
  kNotOpen,          // open() was not called or failed, or close() was called
  kOpenFailed,       // open(2) failed (sys_errno says why)
  kMetaTooLarge,     // meta text longer than kMaxMetaBytes
  kPayloadTooLarge,  // payload longer than kMaxPayloadBytes (nothing written)
  kWriteFailed,      // write(2) failed or wrote short (sys_errno says why)
  kSyncFailed,       // fdatasync(2) failed
  kCloseFailed,      // close(2) failed
};
const char* to_string(WriteError error);

struct WriteStatus {
  WriteError error = WriteError::kNone;
  int sys_errno = 0;  // errno of the failing call, 0 if none
  bool ok() const { return error == WriteError::kNone; }
};
// One line: "<path>: <what>[: <strerror>]".
std::string describe(const WriteStatus& status, std::string_view path);

struct WriterOptions {
  // fdatasync at least this often while records are appended; 0 = after every
  // record. The spec requires at most 1 s.
  std::int64_t sync_interval_ns = 1'000'000'000;
  // Fail instead of replacing an existing file.
  bool exclusive = false;
  // Initial capacity of the record buffer (it grows to the largest record).
  std::size_t initial_buffer_bytes = 64 * 1024;
};

struct WriterCounters {
  std::uint64_t records = 0;        // records written whole
  std::uint64_t bytes = 0;          // bytes written, header included
  std::uint64_t syncs = 0;          // fdatasync calls that succeeded
  std::uint64_t failed_writes = 0;  // append() calls that failed
};

class Writer {
 public:
  Writer() = default;
  ~Writer();  // closes (and syncs) if still open
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  Writer(Writer&& other) noexcept;
  Writer& operator=(Writer&& other) noexcept;

  // Creates (or truncates) `path` and writes the file header with `meta_toml`,
  // then syncs it.
  WriteStatus open(const std::string& path, std::string_view meta_toml,
                   const WriterOptions& options = {});
  bool is_open() const { return fd_ >= 0; }
  const std::string& path() const { return path_; }

  // Appends one whole record; fdatasyncs if the sync interval has passed.
  // A write error leaves the file open: the next append may succeed (a
  // reader skips a partial record as damage).
  WriteStatus append(Channel channel, std::int64_t t_ns, const void* payload, std::size_t size);
  WriteStatus append(Channel channel, std::int64_t t_ns, std::string_view payload) {
    return append(channel, t_ns, payload.data(), payload.size());
  }

  // fdatasync now if records were written since the last sync and the
  // interval has passed; for callers that go quiet for a while.
  WriteStatus sync_if_due();
  // Makes everything appended so far durable (fdatasync now).
  WriteStatus flush();
  // flush() and close the file. Idempotent.
  WriteStatus close();

  const WriterCounters& counters() const { return counters_; }

 private:
  WriteStatus write_all(const std::uint8_t* data, std::size_t size);
  WriteStatus sync_now();

  int fd_ = -1;
  std::string path_;
  WriterOptions options_;
  std::vector<std::uint8_t> buffer_;
  std::int64_t last_sync_ns_ = 0;  // host monotonic
  bool unsynced_ = false;
  WriterCounters counters_;
};

}  // namespace slant::slog
