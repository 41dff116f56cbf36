#pragma once
// A non-blocking UDP socket for the navigation and output links: one
// datagram per call, stamped with the host monotonic clock right at the read.
#include <sys/socket.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace slant::mavlink {

// Host monotonic clock [ns] (CLOCK_MONOTONIC), the time base of recordings.
std::int64_t monotonic_now_ns();

struct Datagram {
  std::size_t size = 0;       // bytes in the caller's buffer
  bool truncated = false;     // the datagram was longer than the buffer
  std::int64_t arrival_ns = 0;
  sockaddr_storage from{};
  socklen_t from_len = 0;
};

class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(UdpSocket&& other) noexcept;
  UdpSocket& operator=(UdpSocket&& other) noexcept;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  // Binds to "IP:PORT" ("0.0.0.0:14540", "[::1]:0"; port 0 = any free port).
  // Returns "" on success, else one line naming the address and the reason.
  std::string bind(const std::string& address);
  // Opens an unbound socket for sending to IPv4 or IPv6 peers.
  std::string open_unbound(bool ipv6 = false);
  void close();
  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  std::uint16_t local_port() const;

  // Takes one waiting datagram into `buffer`; false if none is waiting (or on
  // an error, then `error()` is its errno). Never blocks.
  bool receive(std::uint8_t* buffer, std::size_t capacity, Datagram& datagram);
  // Waits up to `timeout_ms` for a datagram to be waiting (for tools, tests).
  bool wait_readable(int timeout_ms) const;
  // Sends one datagram; false on error (error() says why). Never blocks.
  bool send_to(const std::uint8_t* data, std::size_t size, const sockaddr_storage& to);
  int error() const { return error_; }

 private:
  int fd_ = -1;
  int error_ = 0;
};

}  // namespace slant::mavlink
