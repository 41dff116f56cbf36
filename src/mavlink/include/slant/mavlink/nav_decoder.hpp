#pragma once
// The navigation input: UDP datagrams of MAVLink v1/v2 frames from the
// autopilot in, attitude and position samples stamped in host time out.
//
// Each datagram is parsed on its own with the generated framing code
// (mavlink_frame_char_buffer, the re-entrant form of mavlink_parse_char, with
// this decoder's own parse buffer and status: no global channel state). Used:
// ATTITUDE, ATTITUDE_QUATERNION and LOCAL_POSITION_NED from the configured
// sources only. Everything else is counted: a frame or datagram that is not
// used is dropped for exactly one reason (NavDrop), and other known messages
// from a configured source (HEARTBEAT, ...) are counted as ignored.
//
// Time: samples carry t_ns = the host monotonic time at which the autopilot
// took them, from their time_boot_ms through a BootClockMapper per source
// (see clock_mapper.hpp: sample time plus the link's least latency in the
// last window, minus the configured latency).
//
// Signing: with a signing key configured, only MAVLink 2 frames whose
// signature verifies with that key (SHA-256 truncated to 48 bits, over key,
// header, payload, crc, link id and timestamp) and whose timestamp grows per
// (sysid, compid, link id) stream are accepted; unsigned and v1 frames are
// dropped as kSignature. The signing clock starts at 0, so the first frame of
// each stream sets it (a host without a real-time clock still works); replayed
// frames with older timestamps are refused after that.
//
// No allocation and no system call per datagram; bounded work (one pass over
// the bytes). Not thread-safe: one decoder per receiving thread.
#include <sys/socket.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "slant/mavlink/clock_mapper.hpp"
#include "slant/nav.hpp"

namespace slant::mavlink {

struct NavSource {
  std::uint8_t sysid = 1;
  std::uint8_t compid = 1;  // 0 = any component of this system
};

struct NavDecoderConfig {
  std::vector<NavSource> sources = std::vector<NavSource>(1);  // 1/1; at most kMaxSources
  // Accept datagrams only from this address: "IP" (any port) or "IP:PORT",
  // "[IPv6]:PORT"; empty = from anywhere.
  std::string source_address;
  std::optional<std::array<std::uint8_t, 32>> signing_key;
  bool use_attitude = true;             // ATTITUDE (Euler)
  bool use_attitude_quaternion = true;  // ATTITUDE_QUATERNION
  bool use_local_position = true;       // LOCAL_POSITION_NED
  // Plausibility: a sample beyond these is dropped as kBadValue.
  double max_abs_angle_rad = 3.14159265358979323846;  // |roll|, |pitch| (yaw: 2 pi)
  double max_quaternion_norm_error = 0.01;             // | |q| - 1 |; q is normalised after
  double max_abs_position_m = 1e6;
  double max_speed_m_s = 200.0;
  ClockMapperConfig clock;
};

enum class NavDrop : std::uint8_t {
  kNotMavlink,      // datagram without any MAVLink frame in it
  kTruncated,       // datagram ends inside a frame
  kBadCrc,          // frame of a known message with a wrong checksum
  kUnknownMessage,  // message id not in the dialect (its CRC_EXTRA is unknown)
  kWrongSource,     // sysid/compid not configured, or datagram from another address
  kBadValue,        // NaN, inf or beyond the plausibility limits
  kSignature,       // signing required: unsigned, bad signature or replayed
  kOverflow,        // more samples in one datagram than a NavBatch holds
  kCount
};
const char* to_string(NavDrop reason);

struct NavCounters {
  std::uint64_t datagrams = 0;
  std::uint64_t frames_ok = 0;       // frames that passed framing, crc and signature
  std::uint64_t attitude = 0;        // samples delivered
  std::uint64_t position = 0;
  std::uint64_t ignored = 0;         // other known messages from a configured source
  std::uint64_t clock_resets = 0;    // autopilot reboots seen
  std::array<std::uint64_t, static_cast<std::size_t>(NavDrop::kCount)> dropped{};

  std::uint64_t drops(NavDrop reason) const { return dropped[static_cast<std::size_t>(reason)]; }
  std::uint64_t total_dropped() const;
};

// The samples of one datagram.
struct NavBatch {
  static constexpr int kCapacity = 16;
  std::array<AttitudeSample, kCapacity> attitude;
  std::array<PositionSample, kCapacity> position;
  int attitude_count = 0;
  int position_count = 0;
  void clear() { attitude_count = position_count = 0; }
};

class NavDecoder {
 public:
  static constexpr std::size_t kMaxSources = 8;

  // Throws std::invalid_argument for a bad configuration (start-up only).
  explicit NavDecoder(const NavDecoderConfig& config = {});
  ~NavDecoder();
  NavDecoder(const NavDecoder&) = delete;
  NavDecoder& operator=(const NavDecoder&) = delete;

  // Decodes one datagram that arrived at host time `arrival_ns` from `from`
  // (may be null: the address is then not checked). `out` is cleared and
  // filled; returns the number of samples in it.
  int feed(const std::uint8_t* data, std::size_t size, std::int64_t arrival_ns,
           const sockaddr* from, socklen_t from_len, NavBatch& out);
  int feed(const std::uint8_t* data, std::size_t size, std::int64_t arrival_ns, NavBatch& out) {
    return feed(data, size, arrival_ns, nullptr, 0, out);
  }

  const NavCounters& counters() const { return counters_; }
  const NavDecoderConfig& config() const { return config_; }

  // The host time of the autopilot's boot, measured (TIMESYNC): samples are
  // then stamped time_boot_ms + offset instead of by the arrival-time mapper
  // (which still watches for reboots). clear_boot_offset() goes back to it.
  void set_boot_offset(std::int64_t host_minus_boot_ns) {
    boot_offset_ns_ = host_minus_boot_ns;
    use_boot_offset_ = true;
  }
  void clear_boot_offset() { use_boot_offset_ = false; }

 private:
  struct State;  // generated MAVLink parse state, kept out of this header
  void handle_frame(int source, std::int64_t arrival_ns, NavBatch& out);
  int source_index(std::uint8_t sysid, std::uint8_t compid) const;
  bool address_matches(const sockaddr* from, socklen_t from_len) const;
  void drop(NavDrop reason) { ++counters_.dropped[static_cast<std::size_t>(reason)]; }

  NavDecoderConfig config_;
  std::unique_ptr<State> state_;
  std::array<NavSource, kMaxSources> sources_{};
  std::size_t source_count_ = 0;
  std::array<BootClockMapper, kMaxSources> clocks_;
  bool check_address_ = false;
  sockaddr_storage address_{};
  bool check_port_ = false;
  NavCounters counters_;
  bool use_boot_offset_ = false;
  std::int64_t boot_offset_ns_ = 0;
};

// Parses "IP", "IP:PORT" or "[IPv6]:PORT" (numeric only, no name lookup).
// Returns false for anything else; port_given tells whether a port was there.
bool parse_udp_address(const std::string& text, sockaddr_storage& address, bool& port_given);

}  // namespace slant::mavlink
