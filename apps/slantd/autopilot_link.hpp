#pragma once
// The daemon's link to its autopilot, both ways, as on a real vehicle: a TELEM
// UART ("serial:/dev/ttyAMA0:921600", raw 8N1 through termios) or a UDP port
// ("udp:127.0.0.1:14551", bound; every output goes back to the address the
// autopilot's datagrams came from last, as pymavlink's udpin: does). Read on
// the loop thread without waiting: poll() takes what is there and hands on
// each MAVLink frame (serial) or datagram (UDP) as the navigation decoder's
// unit, plus the few fields the link's own protocol needs (HEARTBEAT,
// COMMAND_ACK, TIMESYNC, time_boot_ms). Like the scanner link, a serial port
// that fails (unplugged, hung up, read error) is closed, counted, and opened
// again once a second until it is back.
#include <sys/socket.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "slant/mavlink/udp.hpp"

namespace slant::daemon {

// What arrived, decoded as far as the link's own protocol needs.
struct LinkFrame {
  std::uint32_t msgid = 0;
  std::uint8_t sysid = 0, compid = 0;
  bool crc_ok = false;
  std::uint8_t heartbeat_type = 0, heartbeat_autopilot = 0;  // HEARTBEAT
  std::uint16_t ack_command = 0;                              // COMMAND_ACK
  std::uint8_t ack_result = 0;
  std::int64_t tc1 = 0, ts1 = 0;                              // TIMESYNC
  std::uint32_t time_boot_ms = 0;  // ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED
};

class LinkSink {
 public:
  virtual ~LinkSink() = default;
  // A unit for the navigation decoder and the recording: a datagram (UDP,
  // `from` its sender) or one frame (serial, `from` null).
  virtual void on_bytes(const std::uint8_t* data, std::size_t n, std::int64_t arrival_ns,
                        const sockaddr* from, socklen_t from_len) = 0;
  virtual void on_frame(const LinkFrame& frame, std::int64_t arrival_ns) = 0;
};

struct AutopilotLinkCounters {
  std::uint64_t rx_bytes = 0, rx_frames = 0, rx_bad = 0;
  std::uint64_t tx_bytes = 0, tx_frames = 0;
  std::uint64_t tx_dropped = 0;  // no room (serial) or no peer yet (UDP), or an error
  std::uint64_t faults = 0, reopens = 0;
};

class AutopilotLink {
 public:
  // Throws std::runtime_error (one line) for a malformed spec.
  explicit AutopilotLink(const std::string& spec);
  ~AutopilotLink();
  AutopilotLink(const AutopilotLink&) = delete;
  AutopilotLink& operator=(const AutopilotLink&) = delete;

  // Opens the port; "" or why not. UDP: a bind failure is for start-up to
  // report; serial: failures are retried by maintain().
  std::string open();
  bool is_serial() const { return serial_; }
  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  const std::string& name() const { return name_; }
  // UDP: whether a datagram has come (so outputs have somewhere to go).
  bool has_peer() const { return !serial_ && peer_len_ > 0; }

  // Takes what is waiting (at most `max_reads` reads) and hands it on.
  void poll(LinkSink& sink, int max_reads = 64);
  // The descriptor hung up or failed (poll saw POLLHUP/POLLERR): close it.
  void fault(const char* why);
  // Once per cycle: a closed serial port is opened again once a second.
  // Returns true when it was (re)opened now.
  bool maintain(std::int64_t now_ns);
  // Sends one frame; false if it could not go (counted in tx_dropped).
  bool send(const std::uint8_t* data, std::size_t n);

  const AutopilotLinkCounters& counters() const { return counters_; }
  // The last fault, for the log ("" if none since the last reopen).
  const std::string& last_fault() const { return last_fault_; }

 private:
  struct Parser;
  void close();
  void on_byte(std::uint8_t b, std::int64_t arrival_ns, LinkSink& sink);
  void deliver(std::int64_t arrival_ns, LinkSink& sink, bool whole_unit);
  std::string open_serial();

  bool serial_ = false;
  std::string device_;
  int baud_ = 0;
  std::string address_;
  std::string name_;
  int fd_ = -1;
  mavlink::UdpSocket udp_;
  sockaddr_storage peer_{};
  socklen_t peer_len_ = 0;
  std::unique_ptr<Parser> parser_;
  std::vector<std::uint8_t> rx_;     // read buffer
  std::vector<std::uint8_t> frame_;  // bytes of the frame being assembled (serial)
  std::int64_t next_open_ns_ = 0;
  std::string last_fault_;
  AutopilotLinkCounters counters_;
};

}  // namespace slant::daemon
