#pragma once
// The one configuration file of the daemon and the replay (TOML). Every key
// has the default of the struct it fills; unknown keys are an error naming
// the key, so a typo never silently falls back to a default.
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "slant/pipeline.hpp"

namespace slant {

struct ScannerConfig {
  std::string serial_device;  // e.g. /dev/ttyACM0 (one of the two)
  std::string tcp_address;    // e.g. 192.168.0.10:10940 (UTM-30LX-EW)
  bool intensity = false;     // ME instead of MD
  // Where the sensor's 24-bit timestamp refers: "step0" (the spec) or "rear"
  // (the rear centre, 180 steps before step 0, as some drivers assume).
  std::string timestamp_at = "step0";
  // Time from a scan's last step to its last byte at the host, used when a
  // scan is placed in time from its arrival (replay of a recording).
  double transfer_delay_ms = 1.0;
};

struct NavSource {
  int sysid = 1;
  int compid = 1;
};

struct LinkConfig {
  std::string nav_udp = "0.0.0.0:14551";   // where navigation arrives
  std::string out_udp = "127.0.0.1:14550"; // where results go
  int sysid = 1;                           // our own MAVLink identity
  int compid = 191;                        // MAV_COMP_ID_ONBOARD_COMPUTER
  std::vector<NavSource> nav_sources{NavSource{}};  // navigation accepted only from these
  std::string nav_source_address;          // and only from this "IP" or "IP:PORT"; empty: any
  double nav_timeout_s = 0.2;              // older navigation makes results invalid
  std::string signing_key_hex;             // 64 hex chars: MAVLink 2 signing on; empty: off
  bool mavlink1 = false;                   // send MAVLink 1 where a message allows it
  // The autopilot's own link, both ways: "serial:DEVICE:BAUD" or "udp:IP:PORT"
  // (bound; results go back to where its datagrams come from). Set, it takes
  // the place of nav_udp and out_udp. Empty: off.
  std::string autopilot;
  double autopilot_rate_hz = 50.0;         // attitude and position asked at this rate
  bool autopilot_copy_to_out_udp = false;  // with autopilot: every result to out_udp too
};

struct RecordingConfig {
  std::string path;                 // empty: no recording unless --record
  double fsync_interval_s = 1.0;    // durable at least this often
  int queue_records = 4096;         // records the loop can hand over before it drops
};

struct RealtimeConfig {
  double rate_hz = 40.0;   // the loop's fixed rate
  int fifo_priority = 0;   // SCHED_FIFO priority, 0 = normal scheduling
  bool lock_memory = false;  // mlockall
  int cpu = -1;            // pin to this CPU, -1 = any
};

struct Config {
  PipelineConfig pipeline;
  ScannerConfig scanner;
  LinkConfig links;
  RecordingConfig recording;
  RealtimeConfig realtime;
};

// "what, where, why": the message names the file, the line and the key.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads a file over the defaults; throws ConfigError.
Config load_config(const std::string& path);
// Applies TOML text on top of config (name is used in messages); throws ConfigError.
void apply_config(std::string_view toml_text, const std::string& name, Config& config);
// Applies a recording's [mount] (and [sensor]) meta table; unknown keys there
// are ignored, as slog.md asks of readers. Throws ConfigError on wrong types.
void apply_recording_meta(std::string_view meta_toml, const std::string& name, Mount& mount);
// The configuration to replay a recording with: the defaults, the
// recording's meta [mount], then the file at config_path (none if empty)
// over them, whose [mount] wins only where it sets one. Returns whether the
// mount came from the file. Throws ConfigError.
bool load_config_for_recording(std::string_view meta_toml, const std::string& recording_name,
                               const std::string& config_path, Config& config);
// The effective configuration as a TOML text that load_config reads back.
std::string to_toml(const Config& config);

}  // namespace slant
