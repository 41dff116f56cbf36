#include "slant/mavlink/udp.hpp"

#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <utility>

#include "slant/mavlink/nav_decoder.hpp"  // parse_udp_address

namespace slant::mavlink {

std::int64_t monotonic_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

UdpSocket::~UdpSocket() { close(); }

UdpSocket::UdpSocket(UdpSocket&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), error_(other.error_) {}

UdpSocket& UdpSocket::operator=(UdpSocket&& other) noexcept {
  if (this != &other) {
    close();
    fd_ = std::exchange(other.fd_, -1);
    error_ = other.error_;
  }
  return *this;
}

void UdpSocket::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

std::string UdpSocket::open_unbound(bool ipv6) {
  close();
  fd_ = ::socket(ipv6 ? AF_INET6 : AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) return std::string("udp: cannot create a socket: ") + std::strerror(errno);
  return {};
}

std::string UdpSocket::bind(const std::string& address) {
  close();
  sockaddr_storage addr{};
  bool port_given = false;
  if (!parse_udp_address(address, addr, port_given) || !port_given) {
    return "udp " + address + ": not IP:PORT or [IPv6]:PORT";
  }
  fd_ = ::socket(addr.ss_family, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) return "udp " + address + ": cannot create a socket: " + std::strerror(errno);
  const socklen_t len = addr.ss_family == AF_INET6 ? sizeof(sockaddr_in6) : sizeof(sockaddr_in);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), len) != 0) {
    const int err = errno;
    close();
    return "udp " + address + ": cannot bind: " + std::strerror(err);
  }
  return {};
}

std::uint16_t UdpSocket::local_port() const {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  if (fd_ < 0 || ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len) != 0) return 0;
  if (addr.ss_family == AF_INET6) {
    return ntohs(reinterpret_cast<const sockaddr_in6&>(addr).sin6_port);
  }
  return ntohs(reinterpret_cast<const sockaddr_in&>(addr).sin_port);
}

bool UdpSocket::receive(std::uint8_t* buffer, std::size_t capacity, Datagram& datagram) {
  datagram.from_len = sizeof datagram.from;
  const ssize_t n = ::recvfrom(fd_, buffer, capacity, MSG_TRUNC | MSG_DONTWAIT,
                               reinterpret_cast<sockaddr*>(&datagram.from), &datagram.from_len);
  datagram.arrival_ns = monotonic_now_ns();
  if (n < 0) {
    error_ = (errno == EAGAIN || errno == EWOULDBLOCK) ? 0 : errno;
    return false;
  }
  datagram.truncated = static_cast<std::size_t>(n) > capacity;
  datagram.size = datagram.truncated ? capacity : static_cast<std::size_t>(n);
  return true;
}

bool UdpSocket::wait_readable(int timeout_ms) const {
  pollfd pfd{fd_, POLLIN, 0};
  return ::poll(&pfd, 1, timeout_ms) > 0 && (pfd.revents & POLLIN) != 0;
}

bool UdpSocket::send_to(const std::uint8_t* data, std::size_t size, const sockaddr_storage& to) {
  const socklen_t len = to.ss_family == AF_INET6 ? sizeof(sockaddr_in6) : sizeof(sockaddr_in);
  const ssize_t n =
      ::sendto(fd_, data, size, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&to), len);
  if (n < 0) {
    error_ = errno;
    return false;
  }
  return true;
}

}  // namespace slant::mavlink
