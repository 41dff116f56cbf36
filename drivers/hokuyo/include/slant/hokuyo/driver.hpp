#pragma once
// The UTM-30LX driver: a non-blocking state machine the daemon calls once per
// cycle (or whenever fd() is readable). It opens the link, brings the sensor to a
// known state (QT, TM2 if it was left in time-adjust mode, VV/PP/II, TM0/TM1.../TM2
// clock sync, BM, MD or ME), stamps every scan with host time, names every fault
// and recovers (QT, RS, reopen with backoff). No allocation per scan.
//
// Noise is not a stall: a damaged MD/ME frame is still a frame of the stream, so
// streaming goes on (the frame counted, never delivered) as long as frames keep
// coming; the stream is restarted only when no frame boundary at all was seen
// for stall_timeout (a silent link, or framing lost). A command whose answer
// arrives damaged (a rejected reply, a garbled echo, junk where the answer should
// be, an info reply with a bad sum) is sent again, up to command_retries times,
// before its time-out counts.
//
// Timing: scans are stamped when their bytes are read. For the clock tracking to
// be exact, call poll() as soon as fd() is readable (or often, e.g. from a thread
// waiting on fd()); a caller that only polls at 40 Hz adds up to one period of
// delay to every arrival time, which the envelope filter cannot tell from offset.
#include <array>
#include <cstdarg>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "slant/hokuyo/clock.hpp"
#include "slant/hokuyo/parser.hpp"
#include "slant/hokuyo/sensor_info.hpp"
#include "slant/hokuyo/transport.hpp"
#include "slant/scan.hpp"

namespace slant::hokuyo {

enum class DriverState : std::uint8_t {
  kClosed,           // link closed, reopening after a backoff
  kConnecting,       // TCP connect in progress
  kStopping,         // QT sent
  kLeavingTimeMode,  // QT answered 0E: TM2 sent
  kResetting,        // RS sent (recovery)
  kQueryVersion,     // VV
  kQueryParameters,  // PP
  kQueryState,       // II
  kSyncEnter,        // TM0
  kSyncRead,         // TM1 round trips
  kSyncLeave,        // TM2
  kLaserOn,          // BM
  kStartStream,      // MD/ME sent, waiting for 00
  kStreaming,
};
const char* state_name(DriverState s);

enum class DriverFault : std::uint8_t {
  kNone,
  kOpenFailed,      // device missing, busy or refused
  kTimeout,         // no answer to a command
  kChecksumErrors,  // scans rejected by the parser (bad sums, lengths) at a high rate
                    // (said once per noisy episode; streaming goes on)
  kErrorStatus,     // the sensor answered an error status (code in the event)
  kStreamStalled,   // streaming, but no frame (intact or damaged) for stall_timeout
  kUnplugged,       // tty hung up / EIO
  kTcpReset,        // TCP peer closed or reset
  kBadParameters,   // PP unreadable or a requested step range outside it
  kLinkError,       // other I/O error (errno in the text)
};
inline constexpr int kDriverFaultCount = 10;
const char* fault_name(DriverFault f);

struct DriverEvent {
  enum class Kind : std::uint8_t {
    kFault,      // something went wrong; fault says what
    kStreaming,  // streaming (again): the sequence completed
    kNote,       // informational (e.g. left TM mode, laser was already on)
  };
  Kind kind = Kind::kNote;
  DriverFault fault = DriverFault::kNone;
  DriverState state = DriverState::kClosed;
  std::int64_t t_ns = 0;
  char status[3] = {0, 0, 0};  // sensor status code for kErrorStatus
  char text[160] = {};         // one line: what, where, why
};

class DriverListener {
 public:
  virtual ~DriverListener() = default;
  // A scan with t_step0_ns and step_period_ns set (host monotonic clock).
  virtual void on_scan(const Scan& scan) = 0;
  // The VV, PP and II answers (for printing), and any other reply.
  virtual void on_reply(const ScipReplyInfo& /*info*/, const ScipReplyLines& /*lines*/) {}
  virtual void on_event(const DriverEvent& /*event*/) {}
};

struct DriverConfig {
  bool intensity = false;     // ME (range + intensity) instead of MD
  int first_step = -1;        // -1: AMIN from PP
  int last_step = -1;         // -1: AMAX from PP
  int cluster = 1;
  bool sync_clock = true;     // TM0/TM1/TM2 before streaming
  int sync_round_trips = 12;
  std::int64_t max_round_trip_ns = 5'000'000;  // TM1 round trips longer are not used
  // The sensor stamps step 0 (SCIP spec); some firmware stamps the rear centre,
  // 180 steps before step 0.
  bool timestamp_at_rear = false;
  std::int64_t transfer_delay_ns = 1'000'000;  // assumed last step -> host, without sync
  std::int64_t reply_timeout_ns = 1'000'000'000;
  // Streaming: restart when no frame boundary (an intact or a damaged scan) was
  // recognised for this long.
  std::int64_t stall_timeout_ns = 300'000'000;
  // A command whose answer came damaged is sent again, at most this many times,
  // once the link has been quiet for retry_quiet_ns (the rest of the damaged
  // answer is not cut into).
  int command_retries = 4;
  std::int64_t retry_quiet_ns = 10'000'000;
  std::int64_t reopen_backoff_min_ns = 50'000'000;
  std::int64_t reopen_backoff_max_ns = 400'000'000;
  // poll() waits for input at most this long (0: never), except during the TM1
  // round trips, where it may wait up to sync_block_ns per call so that each
  // round trip is timed at the moment its answer arrives.
  std::int64_t max_block_ns = 0;
  std::int64_t sync_block_ns = 20'000'000;
  std::size_t max_bytes_per_poll = 64 * 1024;
  // kChecksumErrors when more scans than this are rejected within one second.
  int rejected_per_second_fault = 4;
  // Monotonic clock used to stamp reads (ns). Default CLOCK_MONOTONIC.
  std::int64_t (*clock)() = nullptr;
};

struct DriverStats {
  std::uint64_t scans_delivered = 0;
  std::uint64_t scans_ignored = 0;  // old stream or another request's scans
  std::uint64_t opens = 0;
  std::uint64_t restarts = 0;       // recovery sequences started
  std::uint64_t scans_damaged = 0;   // frames of our stream rejected or skipped (never delivered)
  std::uint64_t replies_damaged = 0; // answers to our commands that came damaged
  std::uint64_t command_retries = 0; // commands sent again after a damaged answer
  std::array<std::uint64_t, kDriverFaultCount> faults{};
  std::int64_t clock_offset_ns = 0;  // host - sensor at the last scan
  double drift_ppm = 0.0;
  int sync_samples_used = 0;
  std::int64_t sync_shortest_round_trip_ns = 0;
  std::uint64_t faults_of(DriverFault f) const { return faults[static_cast<std::size_t>(f)]; }
};

std::int64_t monotonic_ns();

class HokuyoDriver : private ScipListener {
 public:
  HokuyoDriver(std::unique_ptr<Transport> transport, DriverConfig config,
               DriverListener& listener);
  ~HokuyoDriver() override;
  HokuyoDriver(const HokuyoDriver&) = delete;
  HokuyoDriver& operator=(const HokuyoDriver&) = delete;

  // Does what is due now: reads and parses what has arrived (bounded), sends the
  // next command, checks deadlines. Returns the number of scans delivered.
  int poll(std::int64_t now_ns);
  // Stops streaming (QT) and closes the link. poll() reopens unless stopped.
  void stop();

  DriverState state() const { return state_; }
  bool streaming() const { return state_ == DriverState::kStreaming; }
  int fd() const { return transport_->fd(); }
  // Earliest time poll() has something to do without input (deadline / reopen).
  std::int64_t next_deadline_ns() const;
  const SensorParameters& parameters() const { return params_; }
  bool has_parameters() const { return has_params_; }
  const VersionInfo& version() const { return version_; }
  const DriverStats& stats() const { return stats_; }
  const ScipCounters& parser_counters() const { return parser_.counters(); }
  const Transport& transport() const { return *transport_; }
  DriverFault last_fault() const { return last_fault_; }

 private:
  void on_scan(const Scan& scan, const ScipReplyInfo& info) override;
  void on_reply(const ScipReplyInfo& info, const ScipReplyLines& lines) override;
  void on_error(const ScipError& error) override;

  std::int64_t stamp_now() const;
  void try_open(std::int64_t now);
  void opened(std::int64_t now);
  void link_lost(DriverFault fault, const IoResult& r, std::int64_t now);
  void schedule_reopen(std::int64_t now);
  int read_available(std::int64_t now, std::int64_t wait_ns);
  void flush_tx();
  void send(const char* command, DriverState next, std::int64_t now);
  void resend(std::int64_t now);
  void answer_damaged();
  void stream_goes_on();
  void begin_streaming(std::int64_t now);
  void fault(DriverFault f, std::int64_t now, const char* fmt, ...)
      __attribute__((format(printf, 4, 5)));
  void note(std::int64_t now, const char* fmt, ...) __attribute__((format(printf, 3, 4)));
  void emit(DriverEvent::Kind kind, DriverFault f, std::int64_t now, const char* fmt,
            va_list args);
  void recover(std::int64_t now);
  void after_state_query(std::int64_t now);
  void start_laser(std::int64_t now);
  void start_stream(std::int64_t now);
  void check_deadlines(std::int64_t now);
  bool reply_matches(const ScipReplyInfo& info) const;

  std::unique_ptr<Transport> transport_;
  DriverConfig cfg_;
  DriverListener& listener_;
  ScipParser parser_;
  DriverState state_ = DriverState::kClosed;
  bool stopped_ = false;
  DriverFault last_fault_ = DriverFault::kNone;
  DriverStats stats_;

  // Link.
  std::int64_t reopen_at_ns_ = 0;
  std::int64_t backoff_ns_ = 0;
  std::int64_t connect_deadline_ns_ = 0;
  bool open_failure_reported_ = false;
  std::array<char, 8192> rx_{};
  std::array<char, 128> tx_{};
  std::size_t tx_len_ = 0;

  // Command in flight.
  std::array<char, 40> sent_{};
  std::size_t sent_len_ = 0;
  std::int64_t sent_at_ns_ = 0;
  std::int64_t reply_deadline_ns_ = 0;
  bool awaiting_ = false;
  int recovery_level_ = 0;
  int retries_left_ = 0;
  bool answer_damaged_ = false;     // damage seen since the command went out
  std::uint32_t last_answer_hash_ = 0;  // info reply with bad sums, before a retry
  std::int64_t last_rx_ns_ = 0;     // when bytes last arrived

  // Sensor.
  SensorParameters params_;
  bool has_params_ = false;
  VersionInfo version_;
  int first_step_ = 0, last_step_ = 0, cluster_ = 1;
  std::array<char, 24> request_{};  // MD/ME request, for matching scans
  std::size_t request_len_ = 0;

  // Time.
  std::int64_t read_stamp_ns_ = 0;  // when the bytes being parsed were read
  SensorTimeUnwrapper unwrapper_;
  ClockSync sync_;
  bool has_sync_ = false;
  std::int64_t sync_offset_ns_ = 0;
  std::int64_t sync_sensor_ms_ = 0;
  std::int64_t last_tm_ms_ = 0;
  ScanClock scan_clock_;
  std::int64_t last_scan_ns_ = 0;
  std::int64_t last_frame_ns_ = 0;  // last frame of the stream, intact or damaged
  std::int64_t streaming_since_ns_ = 0;

  // Rejection rate.
  std::int64_t reject_window_start_ns_ = 0;
  int rejects_in_window_ = 0;
  bool reject_fault_reported_ = false;

  Scan out_;  // the stamped copy handed to the listener
};

}  // namespace slant::hokuyo
