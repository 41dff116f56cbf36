#pragma once
// The scanner side of the daemon: the UTM-30LX driver on a thread of its own
// that waits on the link's descriptor, so every chunk is stamped the moment it
// can be read (the driver's clock tracking needs that; a 40 Hz poll would add
// up to a period of delay to every arrival). Scans and driver events go to the
// loop through fixed queues; the loop drains them without waiting. Bytes read
// from and written to the scanner go to the recorder, if there is one.
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "realtime.hpp"
#include "slant/config_file.hpp"
#include "slant/hokuyo/driver.hpp"
#include "slant/mavlink/messages.hpp"
#include "spsc.hpp"

namespace slant::daemon {

struct TimedScan {
  Scan scan;
  std::int64_t t_arrival_ns = 0;  // when its last byte was read
};

// Counters the loop reads while the scanner thread runs.
struct ScannerCounters {
  std::atomic<std::uint64_t> scans_delivered{0};  // by the driver
  std::atomic<std::uint64_t> scans_queue_full{0}; // the loop had not taken the previous ones
  std::atomic<std::uint64_t> scans_damaged{0};    // rejected by the SCIP parser
  std::atomic<std::uint64_t> scans_ignored{0};    // of an earlier stream
  std::atomic<std::uint64_t> events_lost{0};
  std::atomic<std::uint64_t> record_drops{0};     // scanner bytes the recorder had no room for
  std::atomic<std::uint64_t> restarts{0};
  // Link noise, as the driver counts it: damaged frames of the stream, damaged
  // answers to its commands, commands sent again.
  std::atomic<std::uint64_t> frames_damaged{0};
  std::atomic<std::uint64_t> replies_damaged{0};
  std::atomic<std::uint64_t> command_retries{0};
  std::atomic<std::uint8_t> driver_state{0};      // hokuyo::DriverState
  std::atomic<std::uint8_t> last_fault{0};        // hokuyo::DriverFault
  std::atomic<std::int64_t> last_scan_ns{0};
  std::atomic<bool> has_parameters{false};
};

// Driver settings from [scanner].
hokuyo::DriverConfig driver_config(const ScannerConfig& scanner);
// The transport [scanner] names; throws std::runtime_error naming the key if
// neither or both of serial and tcp are set, or the address is malformed.
std::unique_ptr<hokuyo::Transport> make_transport(const ScannerConfig& scanner);

class ScannerLink : private hokuyo::DriverListener {
 public:
  static constexpr std::size_t kScanQueue = 8;     // 0.2 s of scans
  static constexpr std::size_t kEventQueue = 32;

  // recording: where scanner traffic goes (null: not recorded).
  ScannerLink(std::unique_ptr<hokuyo::Transport> transport, const hokuyo::DriverConfig& config,
              const RealtimeConfig& realtime, RecordRing* recording);
  ~ScannerLink() override;
  ScannerLink(const ScannerLink&) = delete;
  ScannerLink& operator=(const ScannerLink&) = delete;

  void start();  // starts the thread (throws at start-up)
  void stop();   // stops the stream (QT), closes the link, joins

  SpscRing<TimedScan>& scans() { return scans_; }
  SpscRing<hokuyo::DriverEvent>& events() { return events_; }
  const ScannerCounters& counters() const { return counters_; }
  // The sensor's model as PP named it; valid once counters().has_parameters.
  const char* model() const { return model_; }
  const std::string& link_name() const { return link_name_; }

  // The scanner state for SLANT_HEALTH, at host time now_ns.
  mavlink::ScannerState state(std::int64_t now_ns, std::int64_t scan_period_ns) const;

 private:
  void run();
  void on_scan(const Scan& scan) override;
  void on_event(const hokuyo::DriverEvent& event) override;
  void publish_counters();

  std::unique_ptr<hokuyo::HokuyoDriver> driver_;
  RealtimeConfig realtime_;
  SpscRing<TimedScan> scans_;
  SpscRing<hokuyo::DriverEvent> events_;
  ScannerCounters counters_;
  RecordRing* recording_;
  char model_[64] = {};
  std::string link_name_;
  std::atomic<bool> stop_{false};
  Thread thread_;
};

}  // namespace slant::daemon
