#pragma once
// A UTM-30LX as seen through its SCIP 2.0 port: takes command bytes, answers as
// the real sensor does (scip2.md), streams the sweeps it is given while MD/ME/MS
// is active. No I/O and no clock of its own: the caller passes the model time
// (ns since the sensor was powered) with every call.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "slant/hokuyo/sensor_info.hpp"
#include "slant/scan.hpp"

namespace slant::emulator {

// Bytes waiting to go to the host. Whole replies only: a reply that does not fit
// is dropped (as a sensor drops scans the host does not read).
class OutputQueue {
 public:
  static constexpr std::size_t kCapacity = 128 * 1024;
  // Room for n more bytes?
  bool has_room(std::size_t n) const { return kCapacity - size() >= n; }
  // Pointer where n bytes may be written; commit(n) after writing.
  char* reserve(std::size_t n);
  void commit(std::size_t n) {
    end_ += n;
    committed_ += n;
  }
  const char* data() const { return buf_.data() + begin_; }
  std::size_t size() const { return end_ - begin_; }
  void consume(std::size_t n);
  void clear() {
    consumed_ += size();
    begin_ = end_ = 0;
  }
  // Stream positions: bytes ever queued, and ever taken out (sent or cleared).
  std::uint64_t committed_total() const { return committed_; }
  std::uint64_t consumed_total() const { return consumed_; }

 private:
  std::array<char, kCapacity> buf_{};
  std::size_t begin_ = 0;
  std::size_t end_ = 0;
  std::uint64_t committed_ = 0;
  std::uint64_t consumed_ = 0;
};

struct ModelConfig {
  hokuyo::SensorParameters params;  // UTM-30LX defaults
  hokuyo::VersionInfo version;
  double clock_drift_ppm = 0.0;     // sensor clock rate error vs model time
  std::uint32_t clock_at_zero_ms = 5000;  // counter at model time 0 (after power-up)
  bool timestamp_at_rear = false;   // stamp the rear centre (180 steps before step 0)
  bool start_in_time_mode = false;  // "left in TM mode" by a previous program
  // Time from a command to its answer. Commands of a type already waiting for
  // their answer are refused with 0B (the second-command rule).
  std::int64_t reply_latency_ns = 0;
};

// What the model sent for one scan (the emulator's truth).
struct SentScan {
  std::uint32_t sensor_time_ms = 0;
  std::int64_t t_step0_ns = 0;  // model time
  int first_step = 0, last_step = 0, cluster = 1, count = 0;
  std::uint32_t front_mm = 0;     // value containing step 540 (0 if outside the range)
  std::uint64_t value_sum = 0;    // sum of all range values sent
  bool intensity = false;
};

class SensorModel {
 public:
  explicit SensorModel(ModelConfig config);

  // Command bytes from the host (any split; LF, CR or CRLF end a command).
  void receive(const char* data, std::size_t n, std::int64_t t_ns);
  // Sends answers that are due (with reply_latency_ns > 0).
  void advance(std::int64_t t_ns);
  // A sweep whose step 0 was measured at t_step0_ns: range_mm holds steps
  // 0..kMaxSteps-1. Sent if a stream is running and started before this sweep;
  // `sent` then describes it. `intensity`, if given (the simulator's return
  // model), holds the ME intensity of each step; else ME sends a synthetic one.
  bool sweep(std::int64_t t_step0_ns, const std::uint32_t* range_mm, SentScan* sent = nullptr,
             const std::uint32_t* intensity = nullptr);

  // Faults.
  void power_cycle(std::int64_t t_ns);  // unplugged and back: laser off, clock restarts
  void host_gone();                     // TCP client left: the stream stops
  // The stream stops with this status (e.g. "21", or "50" hardware fault: then MD
  // is refused with the same code until RS).
  void fail_stream(std::string_view status);
  void stall_stream() { stalled_ = true; }  // stops sending scans, still answers

  std::uint32_t sensor_time_ms(std::int64_t t_ns) const;
  OutputQueue& output() { return out_; }
  bool streaming() const { return streaming_; }
  bool laser_on() const { return laser_on_; }
  bool time_mode() const { return time_mode_; }
  std::uint64_t scans_sent() const { return scans_sent_; }
  std::uint64_t scans_dropped() const { return scans_dropped_; }
  const ModelConfig& config() const { return cfg_; }

 private:
  struct Pending {
    std::int64_t due_ns = 0;
    char code[2] = {0, 0};
    std::array<char, 64> line{};
    std::size_t len = 0;
  };
  void command(std::string_view line, std::int64_t t_ns);
  void answer(std::string_view line, std::int64_t t_ns);
  void reply(std::string_view echo, std::string_view status);
  void reply_lines(std::string_view echo, std::string_view status, const std::string_view* lines,
                   int n);
  void scan_command(std::string_view line, std::string_view body, std::int64_t t_ns);
  void stop_stream();
  void reboot(std::int64_t t_ns);

  ModelConfig cfg_;
  OutputQueue out_;
  std::array<char, 64> in_{};
  std::size_t in_len_ = 0;
  bool in_overflow_ = false;
  bool last_was_cr_ = false;
  std::array<Pending, 8> pending_{};
  int n_pending_ = 0;

  // Sensor state.
  bool laser_on_ = false;
  bool time_mode_ = false;
  std::int64_t clock_zero_ns_ = 0;   // model time of the last power-up / RS
  std::int64_t last_rb_ns_ = -1;     // first RB of a pair
  char hardware_fault_[3] = {0, 0, 0};

  // Stream.
  bool streaming_ = false;
  bool stalled_ = false;
  std::array<char, 40> request_{};  // the MD/ME/MS line as received (tag included)
  std::size_t request_len_ = 0;
  char kind_ = 'D';                 // 'D' MD/GD, 'E' ME, 'S' MS/GS
  int first_ = 0, last_ = 0, cluster_ = 1, skip_ = 0, remaining_ = 0;
  bool forever_ = true;
  int skip_count_ = 0;
  std::int64_t stream_start_ns_ = 0;
  // A GD/GS waiting for the next sweep.
  bool single_pending_ = false;

  std::uint64_t scans_sent_ = 0;
  std::uint64_t scans_dropped_ = 0;
  std::array<std::uint32_t, kMaxSteps> values_{};
  std::array<std::uint32_t, kMaxSteps> intensity_{};
};

}  // namespace slant::emulator
