#include "slant/hokuyo/transport.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <utility>

namespace slant::hokuyo {

const char* io_status_name(IoStatus s) {
  switch (s) {
    case IoStatus::kOk: return "ok";
    case IoStatus::kWouldBlock: return "would block";
    case IoStatus::kInProgress: return "in progress";
    case IoStatus::kUnplugged: return "unplugged";
    case IoStatus::kReset: return "connection reset";
    case IoStatus::kNotPresent: return "not present";
    case IoStatus::kBusy: return "busy";
    case IoStatus::kError: return "error";
  }
  return "?";
}

namespace {

IoResult fail(IoStatus s, int e) { return {s, 0, e}; }

// A tty that hung up shows POLLHUP/POLLERR before read() says EIO (or 0 forever).
bool hung_up(int fd) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, 0) < 0) return false;
  return (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0;
}

}  // namespace

SerialTransport::SerialTransport(std::string device)
    : DescriptorTransport("serial " + device), device_(std::move(device)) {}

SerialTransport::~SerialTransport() { close(); }

IoResult SerialTransport::open() {
  close();
  const int fd = ::open(device_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    return fail(e == ENOENT || e == ENXIO || e == ENODEV || e == EIO ? IoStatus::kNotPresent
                : e == EBUSY                                          ? IoStatus::kBusy
                                                                      : IoStatus::kError,
                e);
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    ::close(fd);
    return fail(e == EWOULDBLOCK ? IoStatus::kBusy : IoStatus::kError, e);
  }
  if (::ioctl(fd, TIOCEXCL) != 0) {
    const int e = errno;
    ::close(fd);
    return fail(IoStatus::kError, e);
  }
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    const int e = errno;
    ::close(fd);
    return fail(IoStatus::kError, e);
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CS8 | CLOCAL | CREAD;
  tio.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS | CSTOPB | PARENB);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  ::cfsetispeed(&tio, B115200);  // CDC-ACM ignores it
  ::cfsetospeed(&tio, B115200);
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
    const int e = errno;
    ::close(fd);
    return fail(IoStatus::kError, e);
  }
  ::tcflush(fd, TCIOFLUSH);  // stale bytes of an earlier session
  fd_ = fd;
  return {};
}

void SerialTransport::close() {
  if (fd_ >= 0) {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
    fd_ = -1;
  }
}

IoResult SerialTransport::read(char* buf, std::size_t cap) {
  if (fd_ < 0) return fail(IoStatus::kError, EBADF);
  const ssize_t n = ::read(fd_, buf, cap);
  if (n > 0) return {IoStatus::kOk, static_cast<std::size_t>(n), 0};
  const int e = n < 0 ? errno : 0;
  if (n < 0 && (e == EAGAIN || e == EWOULDBLOCK || e == EINTR)) {
    return hung_up(fd_) ? fail(IoStatus::kUnplugged, EIO) : fail(IoStatus::kWouldBlock, e);
  }
  if (n == 0) {
    // No data with VMIN 0, or a hang-up: poll tells.
    return hung_up(fd_) ? fail(IoStatus::kUnplugged, EIO) : fail(IoStatus::kWouldBlock, 0);
  }
  if (e == EIO || e == ENXIO || e == ENODEV || e == EBADF) return fail(IoStatus::kUnplugged, e);
  return fail(IoStatus::kError, e);
}

IoResult SerialTransport::write(const char* data, std::size_t n) {
  if (fd_ < 0) return fail(IoStatus::kError, EBADF);
  const ssize_t w = ::write(fd_, data, n);
  if (w >= 0) return {IoStatus::kOk, static_cast<std::size_t>(w), 0};
  const int e = errno;
  if (e == EAGAIN || e == EWOULDBLOCK || e == EINTR) return {IoStatus::kOk, 0, e};
  if (e == EIO || e == ENXIO || e == ENODEV) return fail(IoStatus::kUnplugged, e);
  return fail(IoStatus::kError, e);
}

TcpTransport::TcpTransport(std::string host, std::uint16_t port)
    : DescriptorTransport("tcp " + host + ":" + std::to_string(port)), host_(std::move(host)), port_(port) {}

TcpTransport::~TcpTransport() { close(); }

IoResult TcpTransport::open() {
  close();
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  const std::string port = std::to_string(port_);
  // Numeric first: no DNS (and no blocking) for the usual fixed sensor address.
  hints.ai_flags = AI_NUMERICHOST | AI_NUMERICSERV;
  if (::getaddrinfo(host_.c_str(), port.c_str(), &hints, &found) != 0) {
    hints.ai_flags = AI_NUMERICSERV;
    if (::getaddrinfo(host_.c_str(), port.c_str(), &hints, &found) != 0) {
      return fail(IoStatus::kNotPresent, EHOSTUNREACH);
    }
  }
  const int fd = ::socket(found->ai_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    const int e = errno;
    ::freeaddrinfo(found);
    return fail(IoStatus::kError, e);
  }
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  const int rc = ::connect(fd, found->ai_addr, found->ai_addrlen);
  const int e = errno;
  ::freeaddrinfo(found);
  fd_ = fd;
  if (rc == 0) return {};
  if (e == EINPROGRESS) {
    connecting_ = true;
    return fail(IoStatus::kInProgress, e);
  }
  close();
  return fail(e == ECONNREFUSED || e == ENETUNREACH || e == EHOSTUNREACH ? IoStatus::kNotPresent
                                                                         : IoStatus::kError,
              e);
}

IoResult TcpTransport::finish_open() {
  if (fd_ < 0) return fail(IoStatus::kError, EBADF);
  if (!connecting_) return {};
  pollfd p{fd_, POLLOUT, 0};
  if (::poll(&p, 1, 0) <= 0) return fail(IoStatus::kInProgress, EINPROGRESS);
  int err = 0;
  socklen_t len = sizeof err;
  ::getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len);
  if (err != 0) {
    close();
    return fail(err == ECONNREFUSED || err == ENETUNREACH || err == EHOSTUNREACH
                    ? IoStatus::kNotPresent
                    : IoStatus::kError,
                err);
  }
  connecting_ = false;
  return {};
}

void TcpTransport::close() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  connecting_ = false;
}

IoResult TcpTransport::read(char* buf, std::size_t cap) {
  if (fd_ < 0 || connecting_) return fail(IoStatus::kWouldBlock, 0);
  const ssize_t n = ::recv(fd_, buf, cap, 0);
  if (n > 0) return {IoStatus::kOk, static_cast<std::size_t>(n), 0};
  if (n == 0) return fail(IoStatus::kReset, 0);  // orderly close by the peer
  const int e = errno;
  if (e == EAGAIN || e == EWOULDBLOCK || e == EINTR) return fail(IoStatus::kWouldBlock, e);
  if (e == ECONNRESET || e == EPIPE || e == ETIMEDOUT || e == ENOTCONN) {
    return fail(IoStatus::kReset, e);
  }
  return fail(IoStatus::kError, e);
}

IoResult TcpTransport::write(const char* data, std::size_t n) {
  if (fd_ < 0 || connecting_) return {IoStatus::kOk, 0, 0};
  const ssize_t w = ::send(fd_, data, n, MSG_NOSIGNAL);
  if (w >= 0) return {IoStatus::kOk, static_cast<std::size_t>(w), 0};
  const int e = errno;
  if (e == EAGAIN || e == EWOULDBLOCK || e == EINTR) return {IoStatus::kOk, 0, e};
  if (e == ECONNRESET || e == EPIPE || e == ENOTCONN) return fail(IoStatus::kReset, e);
  return fail(IoStatus::kError, e);
}

bool split_host_port(const std::string& text, std::string& host, std::uint16_t& port,
                     bool allow_port_zero) {
  std::size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 >= text.size()) return false;
  std::string h = text.substr(0, colon);
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  unsigned value = 0;
  const char* b = text.data() + colon + 1;
  const char* e = text.data() + text.size();
  const auto [end, ec] = std::from_chars(b, e, value);
  if (ec != std::errc() || end != e || (value == 0 && !allow_port_zero) || value > 65535) {
    return false;
  }
  host = h;
  port = static_cast<std::uint16_t>(value);
  return true;
}

}  // namespace slant::hokuyo
