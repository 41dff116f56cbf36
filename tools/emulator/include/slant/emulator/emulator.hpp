#pragma once
// slant-emulator's engine: a simulated UTM-30LX served in real time on a
// pseudo-terminal (LINK is a symlink to its slave) or on TCP, with the simulated
// navigation sent as MAVLink over UDP and faults injected on schedule. Runs in
// the caller's thread (run()); the accessors marked thread-safe may be called
// from another thread while it runs (tests do).
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "slant/emulator/faults.hpp"
#include "slant/emulator/sensor_model.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/trajectory.hpp"

namespace slant::emulator {

struct EmulatorConfig {
  sim::Scenario scenario;          // load_scenario(path) or built in code
  bool use_tcp = false;
  std::string pty_link;            // --pty LINK
  std::string tcp_host = "127.0.0.1";
  std::uint16_t tcp_port = 10940;  // 0: any free port (see tcp_port())
  std::string nav_udp;             // "HOST:PORT", empty: no navigation output
  FaultPlan faults;
  std::optional<double> drift_ppm;  // overrides the scenario's clock_drift_ppm
  std::int64_t reply_latency_ns = 0;
  bool verbose = false;            // one line per link event on stderr
  // If set, one CSV line per scan sent (for checks by other processes):
  // sensor_time_ms,host_t_step0_ns,first_step,last_step,count,front_mm,value_sum
  std::string truth_path;
  // --pose-from: the vehicle's pose from elsewhere (see pose_from.hpp), and
  // what to tell it when the model clock starts (its host time [ns]).
  const sim::PoseOverride* pose_override = nullptr;
  std::function<void(std::int64_t host_start_ns)> on_start;
};

// One scan as the emulator sent it, with its true host time.
struct ScanTruth {
  SentScan sent;
  std::int64_t host_t_step0_ns = 0;  // CLOCK_MONOTONIC
};

struct LinkEvent {
  enum class Kind { kUnplugged, kReplugged, kClientConnected, kClientGone };
  Kind kind;
  std::int64_t host_ns;
};

struct EmulatorStats {
  std::uint64_t scans_sent = 0;
  std::uint64_t scans_dropped = 0;  // the host did not read fast enough
  // Scans whose last byte went out: every byte as the model made it, or some
  // damaged (corrupt=, burst@, or cut short by a fault); scans queued but never
  // sent (unplugged, hung, rebooted first).
  std::uint64_t scans_offered_intact = 0;
  std::uint64_t scans_offered_damaged = 0;
  std::uint64_t scans_not_sent = 0;
  std::uint64_t bytes_sent = 0;
  std::uint64_t bytes_corrupted = 0;
  std::uint64_t nav_messages = 0;
  std::uint64_t commands_bytes = 0;
};

class Emulator {
 public:
  // Creates the link (pty + symlink, or the listening socket) and the nav socket.
  // Throws std::runtime_error with one clear line on failure.
  explicit Emulator(EmulatorConfig config);
  ~Emulator();
  Emulator(const Emulator&) = delete;
  Emulator& operator=(const Emulator&) = delete;

  // Serves until `stop` is set or duration_s has passed (0: no limit).
  void run(const std::atomic<bool>& stop, double duration_s = 0.0);

  std::string link_description() const;  // "/tmp/utm -> /dev/pts/3" or "tcp 127.0.0.1:10940"
  std::uint16_t tcp_port() const;        // actual port (thread-safe)

  // Thread-safe.
  bool find_truth(std::uint32_t sensor_time_ms, ScanTruth& out) const;
  std::vector<LinkEvent> link_events() const;
  EmulatorStats stats() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace slant::emulator
