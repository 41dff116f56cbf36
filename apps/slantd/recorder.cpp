#include "recorder.hpp"

#include <time.h>

#include <algorithm>
#include <cstdio>

#include "schedule.hpp"

namespace slant::daemon {

namespace {
constexpr std::size_t kRingBytesPerRecord = 1024;
constexpr std::size_t kMinRingBytes = 256 * 1024;
constexpr std::size_t kMaxRingBytes = 64 * 1024 * 1024;
std::size_t ring_bytes(std::size_t records) {
  return std::clamp(records * kRingBytesPerRecord, kMinRingBytes, kMaxRingBytes);
}
constexpr std::int64_t kMetaWaitNs = 3'000'000'000;  // how long to wait for the PP answer
constexpr std::int64_t kHoldBackNs = 200'000'000;    // see drain()
constexpr std::int64_t kPauseNs = 20'000'000;        // between two drains
// A record waits in its queue at most the hold-back plus one pause before it
// reaches the kernel: a quarter of the sync interval at most, so that what a
// killed daemon loses stays well within fsync_interval_s, as what a power cut
// loses does.
std::int64_t hold_back_ns(std::int64_t fsync_interval_ns) {
  return std::clamp<std::int64_t>(fsync_interval_ns / 5, 0, kHoldBackNs);
}
std::int64_t pause_ns(std::int64_t fsync_interval_ns) {
  return std::clamp<std::int64_t>(fsync_interval_ns / 20, 1'000'000, kPauseNs);
}
}  // namespace

Recorder::Recorder(std::string path, std::int64_t fsync_interval_ns, std::size_t queue_records)
    : path_(std::move(path)),
      fsync_interval_ns_(fsync_interval_ns),
      loop_(ring_bytes(queue_records), queue_records),
      scanner_(ring_bytes(queue_records), queue_records),
      buffer_(64 * 1024) {}

Recorder::~Recorder() { stop(); }  // (an abandoned one is never destroyed: Daemon)

void Recorder::start(std::function<bool(std::string& meta, bool must)> meta) {
  meta_ = std::move(meta);
  stop_.store(false);
  thread_.start("slantd-recorder", [this] { run(); });
}

bool Recorder::stop() {
  if (!thread_.running()) return !abandoned_;
  stop_.store(true);
  if (!thread_.join_within(kStopWaitNs)) abandoned_ = true;
  return !abandoned_;
}

std::string Recorder::error() const {
  if (abandoned_) {
    return path_ + ": the writer did not finish within " +
           std::to_string(kStopWaitNs / 1'000'000'000) +
           " s (a hung disk?); records still queued are lost";
  }
  return error_set_.load() ? error_ : std::string();
}

void Recorder::run() {
  const std::int64_t started = monotonic_now_ns();
  std::string meta;
  bool opened = false;
  while (true) {
    const bool stopping = stop_.load();
    if (!opened && !open_failed_.load()) {
      const bool must = stopping || monotonic_now_ns() - started > kMetaWaitNs;
      if (meta_(meta, must)) {
        slog::WriterOptions options;
        options.sync_interval_ns = fsync_interval_ns_;
        const slog::WriteStatus s = writer_.open(path_, meta, options);
        if (s.ok()) {
          opened = true;
        } else {
          error_ = slog::describe(s, path_);
          error_set_.store(true);
          open_failed_.store(true);
          std::fprintf(stderr, "slantd: recording: %s; not recording\n", error_.c_str());
        }
      }
    }
    if (opened || open_failed_.load()) drain(stopping);
    if (opened) {
      const slog::WriteStatus s = writer_.sync_if_due();
      if (!s.ok()) counters_.write_errors.fetch_add(1);
    }
    if (stopping) break;
    const timespec pause{0, static_cast<long>(pause_ns(fsync_interval_ns_))};  // 50/s: plenty for a disk
    ::nanosleep(&pause, nullptr);
  }
  if (opened) {
    const slog::WriteStatus s = writer_.close();
    if (!s.ok() && !error_set_.load()) {
      error_ = slog::describe(s, path_);
      error_set_.store(true);
    }
  }
}

// Writes queued records oldest first across both queues. Each queue is in
// time order (its producer stamps a record just before it queues it), so
// holding back the last 200 ms (less with a sync interval under 1 s, see
// hold_back_ns) lets a record stamped a moment earlier on the other thread, and
// queued a moment later, still go first: the file is in time order across
// channels. Without `everything`, at most what was queued when it began (so
// stop_ is seen).
bool Recorder::drain(bool everything) {
  const std::int64_t write_before =
      everything ? INT64_MAX : monotonic_now_ns() - hold_back_ns(fsync_interval_ns_);
  std::size_t budget = everything ? SIZE_MAX : loop_.records() + scanner_.records();
  while (budget-- > 0) {
    RecordRing::Header a{}, b{};
    const bool has_a = loop_.peek(a);
    const bool has_b = scanner_.peek(b);
    if (!has_a && !has_b) return true;
    RecordRing& ring = (has_a && (!has_b || a.t_ns <= b.t_ns)) ? loop_ : scanner_;
    const RecordRing::Header& h = (&ring == &loop_) ? a : b;
    if (h.t_ns >= write_before) return false;
    if (h.size > buffer_.size()) buffer_.resize(h.size);
    ring.pop(h, buffer_.data());
    if (open_failed_.load()) continue;  // not recording: just keep the queues empty
    const slog::WriteStatus s =
        writer_.append(static_cast<slog::Channel>(h.channel), h.t_ns, buffer_.data(), h.size);
    if (s.ok()) {
      counters_.written.fetch_add(1, std::memory_order_relaxed);
    } else {
      if (counters_.write_errors.fetch_add(1) == 0) {
        error_ = slog::describe(s, path_);
        error_set_.store(true);
        std::fprintf(stderr, "slantd: recording: %s (further write errors are only counted)\n",
                     error_.c_str());
      }
    }
  }
  return false;
}

}  // namespace slant::daemon
