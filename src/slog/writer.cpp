#include "slant/slog/writer.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <utility>

#include "endian.hpp"

namespace slant::slog {
namespace {

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// A short write on a regular file means the disk is full; retrying more than a
// few times would only spin.
constexpr int kMaxWriteAttempts = 8;

}  // namespace

const char* to_string(WriteError error) {
  switch (error) {
    case WriteError::kNone: return "ok";
    case WriteError::kNotOpen: return "recording is not open";
    case WriteError::kOpenFailed: return "cannot create the recording";
    case WriteError::kMetaTooLarge: return "meta text longer than 1 MiB";
    case WriteError::kPayloadTooLarge: return "record payload longer than 16 MiB, not written";
    case WriteError::kWriteFailed: return "write failed";
    case WriteError::kSyncFailed: return "fdatasync failed";
    case WriteError::kCloseFailed: return "close failed";
  }
  return "unknown error";
}

std::string describe(const WriteStatus& status, std::string_view path) {
  std::string line(path);
  line += ": ";
  line += to_string(status.error);
  if (status.sys_errno != 0) {
    line += ": ";
    line += std::strerror(status.sys_errno);
  }
  return line;
}

Writer::~Writer() { close(); }

Writer::Writer(Writer&& other) noexcept { *this = std::move(other); }

Writer& Writer::operator=(Writer&& other) noexcept {
  if (this != &other) {
    close();
    fd_ = std::exchange(other.fd_, -1);
    path_ = std::move(other.path_);
    options_ = other.options_;
    buffer_ = std::move(other.buffer_);
    last_sync_ns_ = other.last_sync_ns_;
    unsynced_ = std::exchange(other.unsynced_, false);
    counters_ = other.counters_;
  }
  return *this;
}

WriteStatus Writer::open(const std::string& path, std::string_view meta_toml,
                         const WriterOptions& options) {
  close();
  path_ = path;
  options_ = options;
  counters_ = {};
  if (meta_toml.size() > kMaxMetaBytes) return {WriteError::kMetaTooLarge, 0};

  // O_NONBLOCK for the open only: a FIFO nobody reads fails at once (ENXIO)
  // instead of blocking the writer for ever; writes block as usual.
  int flags = O_WRONLY | O_CREAT | O_CLOEXEC | O_NONBLOCK | (options.exclusive ? O_EXCL : O_TRUNC);
  fd_ = ::open(path.c_str(), flags, 0644);
  if (fd_ < 0) return {WriteError::kOpenFailed, errno};
  ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) & ~O_NONBLOCK);

  const std::size_t header_bytes = kFileHeaderFixedBytes + meta_toml.size() + kRecordCrcBytes;
  buffer_.reserve(std::max(options.initial_buffer_bytes, header_bytes));
  buffer_.resize(header_bytes);
  std::uint8_t* p = buffer_.data();
  std::memcpy(p, kFileMagic, sizeof kFileMagic);
  detail::put_u16(p + 8, kVersion);
  detail::put_u16(p + 10, 0);  // flags
  detail::put_u32(p + 12, static_cast<std::uint32_t>(meta_toml.size()));
  if (!meta_toml.empty()) {
    std::memcpy(p + kFileHeaderFixedBytes, meta_toml.data(), meta_toml.size());
  }
  const std::size_t crc_at = kFileHeaderFixedBytes + meta_toml.size();
  detail::put_u32(p + crc_at, crc32(p, crc_at));

  WriteStatus status = write_all(buffer_.data(), buffer_.size());
  if (status.ok()) status = sync_now();
  if (!status.ok()) {
    ::close(fd_);
    fd_ = -1;
  }
  return status;
}

WriteStatus Writer::append(Channel channel, std::int64_t t_ns, const void* payload,
                           std::size_t size) {
  if (fd_ < 0) {
    ++counters_.failed_writes;
    return {WriteError::kNotOpen, 0};
  }
  if (size > kMaxPayloadBytes) {
    ++counters_.failed_writes;
    return {WriteError::kPayloadTooLarge, 0};
  }
  const std::size_t total = kRecordOverheadBytes + size;
  buffer_.resize(total);  // no allocation once the largest record has been seen
  std::uint8_t* p = buffer_.data();
  std::memcpy(p, kRecordSync, sizeof kRecordSync);
  p[4] = static_cast<std::uint8_t>(channel);
  p[5] = p[6] = p[7] = 0;
  detail::put_u64(p + 8, static_cast<std::uint64_t>(t_ns));
  detail::put_u32(p + 16, static_cast<std::uint32_t>(size));
  if (size > 0) std::memcpy(p + kRecordHeaderBytes, payload, size);
  const std::size_t crc_at = kRecordHeaderBytes + size;
  detail::put_u32(p + crc_at, crc32(p + kRecordCrcStart, crc_at - kRecordCrcStart));

  WriteStatus status = write_all(p, total);
  if (!status.ok()) {
    ++counters_.failed_writes;
    return status;
  }
  ++counters_.records;
  unsynced_ = true;
  return sync_if_due();
}

WriteStatus Writer::write_all(const std::uint8_t* data, std::size_t size) {
  std::size_t done = 0;
  for (int attempt = 0; attempt < kMaxWriteAttempts && done < size; ++attempt) {
    const ssize_t n = ::write(fd_, data + done, size - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return {WriteError::kWriteFailed, errno};
    }
    done += static_cast<std::size_t>(n);
    counters_.bytes += static_cast<std::uint64_t>(n);
  }
  if (done < size) return {WriteError::kWriteFailed, ENOSPC};
  return {};
}

WriteStatus Writer::sync_now() {
  // EINVAL: a file that cannot be synced (a pipe, a character device): its
  // bytes are as far as they go.
  if (::fdatasync(fd_) != 0 && errno != EINVAL) return {WriteError::kSyncFailed, errno};
  ++counters_.syncs;
  unsynced_ = false;
  last_sync_ns_ = monotonic_ns();
  return {};
}

WriteStatus Writer::sync_if_due() {
  if (fd_ < 0) return {WriteError::kNotOpen, 0};
  if (!unsynced_) return {};
  if (monotonic_ns() - last_sync_ns_ < options_.sync_interval_ns) return {};
  return sync_now();
}

WriteStatus Writer::flush() {
  if (fd_ < 0) return {WriteError::kNotOpen, 0};
  return sync_now();
}

WriteStatus Writer::close() {
  if (fd_ < 0) return {};
  WriteStatus status = sync_now();
  if (::close(fd_) != 0 && status.ok()) status = {WriteError::kCloseFailed, errno};
  fd_ = -1;
  return status;
}

}  // namespace slant::slog
