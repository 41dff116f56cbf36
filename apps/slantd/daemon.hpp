#pragma once
// slantd's loop: a fixed-rate cycle (40 Hz by default) on absolute deadlines.
// Per cycle: drain the navigation socket, take the scans and events the
// scanner thread has queued, run each scan through the onboard chain (the
// same code as slant-replay), publish the results as MAVLink on the output
// link, update health. After start-up the cycle allocates nothing, never
// waits for I/O and does bounded work; the recorder, the status printer and
// the scanner driver run on threads of their own.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "autopilot_link.hpp"
#include "slant/onboard_chain.hpp"
#include "outputs.hpp"
#include "recorder.hpp"
#include "scanner_link.hpp"
#include "schedule.hpp"
#include "slant/mavlink/autopilot.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/mavlink/udp.hpp"
#include "spsc.hpp"

namespace slant::daemon {

// Thrown by the constructor and start(): one line, what and why.
class StartupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DaemonOptions {
  Config config;
  std::string record_path;     // "" = config.recording.path
  double duration_s = 0.0;     // 0 = until SIGINT/SIGTERM
  bool print_status = true;    // one status line per second on stdout
  std::string meta_note;       // extra line in the recording's meta ([daemon] note)
};

// Why scans were not turned into results.
struct ScanDrops {
  std::uint64_t damaged = 0;        // rejected by the SCIP parser (bad sums, lengths)
  std::uint64_t queue_full = 0;     // the loop had not taken the earlier ones
  std::uint64_t no_navigation = 0;  // processed without a pose: no height, no points
  std::uint64_t total() const { return damaged + queue_full + no_navigation; }
};

// Everything the status line and the summary show; a copy, made by the loop.
struct Status {
  std::int64_t t_ns = 0;
  double uptime_s = 0.0;
  bool height_valid = false;
  double height_m = 0.0;
  double height_sigma_m = 0.0;
  bool nav_ok = false;
  std::int64_t nav_age_ms = -1;  // -1: none yet
  mavlink::ScannerState scanner = mavlink::ScannerState::kUnknown;
  int boxes = 0;
  mavlink::GateState gate_state = mavlink::GateState::kNone;
  double gate_n = 0.0, gate_e = 0.0, gate_width_m = 0.0;
  int gate_hits = 0;
  std::uint64_t cycles = 0;
  std::uint64_t missed_deadlines = 0;
  std::uint64_t late_cycles = 0;
  std::int64_t cycle_last_ns = 0;
  std::int64_t cycle_worst_ns = 0;      // wall time from wake-up to the end of the work
  std::int64_t cycle_cpu_worst_ns = 0;  // CPU time the work took (preemption left out)
  std::int64_t cycle_cpu_mean_ns = 0;
  std::int64_t cycle_cpu_p99_ns = 0;
  std::int64_t wake_p50_ns = 0, wake_p99_ns = 0, wake_max_ns = 0;
  std::uint64_t scans_processed = 0;
  std::uint64_t scans_per_s = 0;  // in the last second
  ScanDrops drops;
  std::uint64_t scanner_restarts = 0;
  // The scanner link's noise: of the frames of the stream in the last
  // kNoiseWindowS seconds, the share damaged (-1: no frames in the window).
  static constexpr int kNoiseWindowS = 5;
  double link_damaged_pct = -1.0;
  bool link_noisy = false;  // at least 1 % and 3 frames damaged in the window
  std::uint64_t link_frames_damaged = 0;
  std::uint64_t link_replies_damaged = 0;
  std::uint64_t link_command_retries = 0;
  std::uint64_t nav_datagrams = 0;
  std::uint64_t nav_samples = 0;
  std::array<std::uint64_t, static_cast<std::size_t>(mavlink::NavDrop::kCount)> nav_dropped{};
  std::uint64_t nav_truncated = 0;  // datagrams longer than the receive buffer
  std::uint64_t nav_wrong_address = 0;  // from an address other than [links] nav_source_address
  std::uint64_t out_messages = 0;
  std::uint64_t out_send_errors = 0;
  std::uint64_t distance_sensor_sent = 0;
  static constexpr std::size_t kHeightStatuses = 8;
  std::array<std::uint64_t, kHeightStatuses> height_status{};  // per scan, by HeightStatus
  std::uint64_t heights_withheld = 0;  // valid, but navigation went stale before sending
  std::uint64_t record_drops = 0;     // records the recorder had no room for
  std::uint64_t records_written = 0;
  std::uint64_t log_lines_lost = 0;
  // Page faults the loop thread took after its first second (once warm, a
  // fault is a stall the cycle did not budget for: memory touched for the
  // first time, or copied after a fork). -1: not a second old yet.
  std::int64_t loop_page_faults = -1;
  // The autopilot link ([links] autopilot), if there is one.
  bool autopilot_link = false;
  bool autopilot_open = false;
  bool autopilot_seen = false;       // its HEARTBEAT has come
  bool autopilot_streaming = false;  // attitude and position arriving
  bool timesync_valid = false;
  double timesync_offset_ms = 0.0;   // host time of the autopilot's boot [ms]
  double timesync_spread_ms = 0.0;
  double timesync_rtt_ms = 0.0;
  double timesync_drift_ppm = 0.0;
  std::uint64_t timesync_answers = 0;
  std::uint64_t stream_requests = 0;
  std::uint64_t stream_acks = 0;
  std::uint64_t autopilot_reboots = 0;
  std::uint32_t attitude_msgid = 0;  // the attitude message asked for
  AutopilotLinkCounters autopilot;
};

class Daemon : private LinkSink {
 public:
  // Binds the navigation socket, opens the output socket, allocates
  // everything. Throws StartupError.
  explicit Daemon(const DaemonOptions& options);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // The navigation socket's port (for --sim, when port 0 was asked for).
  std::uint16_t nav_port() const { return nav_socket_.local_port(); }
  // The scanner link ([scanner] unless --sim changed it). Throws StartupError.
  void set_scanner(std::unique_ptr<hokuyo::Transport> transport);

  // Runs the loop until `stop` is set or the duration has passed; then stops
  // the threads and closes the recording. Returns the exit code (0; 1 if the
  // recording failed).
  int run(const std::atomic<bool>& stop);

  // Only after run() returned, or from the loop thread.
  const Status& status() const { return status_; }
  std::string summary() const;
  // For the housekeeping thread: a consistent copy of the last status.
  Status status_copy() const;
  const DurationStats& wake_latency() const { return wake_; }
  const DurationStats& cycle_time() const { return cycle_; }

  // Optional check run once a second from the housekeeping thread (e.g. that
  // the emulator still runs); a non-empty result is printed on stderr.
  void set_watchdog(std::function<std::string()> check) { watchdog_ = std::move(check); }
  // Optional hook on the loop thread: called at the start of every cycle with
  // its number (1, 2, ...), and with kLoopEnded when the loop has ended (for
  // tests and instrumentation; it must not block).
  static constexpr std::uint64_t kLoopEnded = ~std::uint64_t{0};
  void set_cycle_hook(std::function<void(std::uint64_t cycle)> hook) {
    cycle_hook_ = std::move(hook);
  }

 private:
  struct LogLine {
    char text[200];
  };
  void cycle(std::int64_t now_ns);
  void drain_nav(std::int64_t budget);
  void take_events();
  void take_scans();
  void on_scan(const ScanResult& r, std::int64_t t_arrival_ns);
  void publish_obstacles(std::int64_t now_ns);
  void publish_boxes_and_gate(std::int64_t now_ns);
  void publish_health(std::int64_t now_ns);
  void update_status(std::int64_t now_ns);
  void send(std::size_t frame_bytes);
  void statustext(std::uint8_t severity, const char* text);
  void log(const char* fmt, ...) __attribute__((format(printf, 2, 3)));
  void record_event(std::int64_t t_ns, const char* text);
  bool nav_fresh(std::int64_t now_ns, std::int64_t* age_ns) const;
  bool from_nav_source(const sockaddr_storage& from) const;
  void housekeeping();
  // The autopilot link.
  void drain_autopilot();
  void autopilot_cycle(std::int64_t now_ns);
  void on_bytes(const std::uint8_t* data, std::size_t n, std::int64_t arrival_ns,
                const sockaddr* from, socklen_t from_len) override;
  void on_frame(const LinkFrame& frame, std::int64_t arrival_ns) override;
  void send_control(std::size_t frame_bytes);
  std::string meta_text(bool must, bool& ready) const;

  DaemonOptions options_;
  Config config_;
  std::int64_t period_ns_;
  std::int64_t nav_timeout_ns_;
  mavlink::UdpSocket nav_socket_;
  mavlink::UdpSocket out_socket_;
  sockaddr_storage out_to_{};
  mavlink::Sender sender_;
  std::unique_ptr<OnboardChain> chain_;
  std::unique_ptr<AutopilotLink> autopilot_;
  mavlink::StreamRequester streams_;
  mavlink::TimeSync timesync_;
  std::uint64_t timesync_resets_seen_ = 0;
  std::uint64_t stream_reboots_seen_ = 0;
  bool autopilot_was_streaming_ = false;
  std::uint64_t autopilot_faults_seen_ = 0;
  bool copy_out_ = false;  // results to out_udp as well as to the autopilot
  std::unique_ptr<ScannerLink> scanner_;
  std::unique_ptr<Recorder> recorder_;
  CycleTimer timer_;
  FixedRateSchedule schedule_;
  DurationStats wake_;
  DurationStats cycle_;
  DurationStats cycle_cpu_;
  HeightRange height_range_;
  SectorConfig sectors_;
  GateOutput gate_;

  // Loop state.
  std::vector<std::uint8_t> datagram_;
  mavlink::FrameBuffer frame_{};
  mavlink::ObstacleDistance obstacle_distance_{};
  std::vector<std::pair<double, int>> box_order_;  // reserved to the box capacity
  std::int64_t start_ns_ = 0;
  std::int64_t next_second_ns_ = 0;
  std::uint64_t cycle_index_ = 0;
  int scans_this_cycle_ = 0;
  bool have_pose_ = false;
  Pose last_pose_;
  std::int64_t last_pose_ns_ = 0;
  bool last_nav_ok_ = false;
  bool nav_ever_ok_ = false;
  std::uint64_t scans_at_last_second_ = 0;
  std::int64_t loop_faults_when_warm_ = -1;  // the loop thread's faults after its first second
  std::uint64_t distance_sensor_sent_ = 0;
  std::array<std::uint64_t, Status::kHeightStatuses> height_status_{};
  std::uint64_t heights_withheld_ = 0;
  bool gate_reported_ = false;  // a SLANT_GATE with a gate went out since the last "none"
  std::uint64_t out_messages_ = 0;
  std::uint64_t out_send_errors_ = 0;
  std::uint64_t nav_truncated_ = 0;
  std::uint64_t nav_wrong_address_ = 0;
  sockaddr_storage nav_source_{};
  bool check_nav_source_ = false;
  bool check_nav_source_port_ = false;
  std::uint64_t record_drops_ = 0;
  std::uint64_t record_drops_reported_ = 0;
  bool recording_dropping_ = false;
  bool recording_failed_said_ = false;
  bool recording_stalled_ = false;
  std::uint64_t records_written_seen_ = 0;
  std::int64_t records_written_at_ns_ = 0;
  std::uint64_t events_seen_ = 0;
  // Link noise: (delivered, damaged) at each of the last seconds; when it was said.
  std::array<std::pair<std::uint64_t, std::uint64_t>, Status::kNoiseWindowS + 1> noise_ring_{};
  std::uint64_t noise_seconds_ = 0;
  bool noise_said_ = false;
  std::int64_t noise_said_ns_ = 0;
  std::array<std::uint64_t, hokuyo::kDriverFaultCount> faults_seen_{};

  // Hand-over to the housekeeping thread.
  Status status_;
  mutable std::mutex status_mutex_;
  Status shared_status_;
  std::atomic<bool> status_fresh_{false};
  SpscRing<LogLine> log_;
  std::atomic<std::uint64_t> log_lost_{0};
  std::atomic<bool> housekeeping_stop_{false};
  Thread housekeeping_thread_;
  std::function<std::string()> watchdog_;
  std::function<void(std::uint64_t)> cycle_hook_;
};

}  // namespace slant::daemon
