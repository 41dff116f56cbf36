#pragma once
// The recording (--record / [recording] path): the loop and the scanner thread
// hand records to two preallocated queues without waiting; the recorder's own
// thread writes them to the .slog file in time order (slog::Writer, whose
// fdatasync may block on the disk). A queue that is full drops the record and
// counts it: a slow disk never stalls the loop.
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "realtime.hpp"
#include "slant/slog/writer.hpp"
#include "spsc.hpp"

namespace slant::daemon {

struct RecorderCounters {
  std::atomic<std::uint64_t> written{0};
  std::atomic<std::uint64_t> write_errors{0};
};

class Recorder {
 public:
  // queue_records: records each queue holds at once; each queue gets
  // queue_records KiB of room (256 KiB .. 64 MiB; a scan is about 3.3 KiB).
  Recorder(std::string path, std::int64_t fsync_interval_ns, std::size_t queue_records);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  RecordRing& loop_queue() { return loop_; }
  RecordRing& scanner_queue() { return scanner_; }

  // Starts the writer thread. The file is created once meta() returns a
  // text (the meta waits for the sensor's PP answer, at most a few seconds),
  // records wait in the queues until then. Throws nothing; an open failure is
  // reported through error().
  void start(std::function<bool(std::string& meta, bool must)> meta);
  // Writes what is queued, closes the file (synced), joins. A writer thread
  // that does not end within kStopWaitNs (stuck in a write to a hung disk) is
  // left behind: stop() returns false, error() says so, and the Recorder must
  // then outlive the process (abandoned()).
  static constexpr std::int64_t kStopWaitNs = 5'000'000'000;
  bool stop();
  bool abandoned() const { return abandoned_; }
  // Set once the recording has failed (open or write); error() says how.
  bool failed() const { return error_set_.load(); }

  const std::string& path() const { return path_; }
  const RecorderCounters& counters() const { return counters_; }
  bool open_failed() const { return open_failed_.load(); }
  // The first error, as one line (valid once the thread has stopped or reported it).
  std::string error() const;

 private:
  void run();
  bool drain(bool everything);

  std::string path_;
  std::int64_t fsync_interval_ns_;
  RecordRing loop_;
  RecordRing scanner_;
  std::vector<std::uint8_t> buffer_;
  slog::Writer writer_;
  std::function<bool(std::string&, bool)> meta_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> open_failed_{false};
  RecorderCounters counters_;
  std::string error_;
  std::atomic<bool> error_set_{false};
  bool abandoned_ = false;
  Thread thread_;
};

}  // namespace slant::daemon
