#include "autopilot_link.hpp"

#include <fcntl.h>
#include <slant/mavlink.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace slant::daemon {

struct AutopilotLink::Parser {
  mavlink_message_t rx{};
  mavlink_status_t status{};
  mavlink_message_t msg{};
  mavlink_status_t msg_status{};
  bool idle() const {
    return status.parse_state == MAVLINK_PARSE_STATE_IDLE ||
           status.parse_state == MAVLINK_PARSE_STATE_UNINIT;
  }
};

namespace {

speed_t baud_constant(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 1500000: return B1500000;
    case 2000000: return B2000000;
    default: return B0;
  }
}

constexpr std::int64_t kReopenEveryNs = 1'000'000'000;

}  // namespace

AutopilotLink::AutopilotLink(const std::string& spec) : parser_(std::make_unique<Parser>()) {
  rx_.resize(65536);
  frame_.reserve(MAVLINK_MAX_PACKET_LEN);
  if (spec.rfind("serial:", 0) == 0) {
    const std::string rest = spec.substr(7);
    const auto colon = rest.rfind(':');
    if (colon == std::string::npos || colon == 0) {
      throw std::runtime_error("[links] autopilot: '" + spec + "' is not serial:DEVICE:BAUD");
    }
    device_ = rest.substr(0, colon);
    const std::string baud = rest.substr(colon + 1);
    if (baud.empty() || baud.find_first_not_of("0123456789") != std::string::npos ||
        baud.size() > 8 || baud_constant(std::stoi(baud)) == B0) {
      throw std::runtime_error("[links] autopilot: baud rate '" + baud +
                               "' is not one of 9600 .. 2000000 (e.g. 57600, 115200, 921600)");
    }
    baud_ = std::stoi(baud);
    serial_ = true;
    name_ = "serial " + device_ + " at " + baud + " baud";
  } else if (spec.rfind("udp:", 0) == 0) {
    address_ = spec.substr(4);
    name_ = "udp " + address_;
  } else {
    throw std::runtime_error("[links] autopilot: '" + spec +
                             "' is neither serial:DEVICE:BAUD nor udp:IP:PORT");
  }
}

AutopilotLink::~AutopilotLink() { close(); }

std::string AutopilotLink::open_serial() {
  const int fd = ::open(device_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return device_ + ": " + std::strerror(errno);
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    const int err = errno;
    ::close(fd);
    return device_ + ": not a terminal: " + std::strerror(err);
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS | CSTOPB);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  ::cfsetispeed(&tio, baud_constant(baud_));
  ::cfsetospeed(&tio, baud_constant(baud_));
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
    const int err = errno;
    ::close(fd);
    return device_ + ": cannot set " + std::to_string(baud_) + " baud raw: " + std::strerror(err);
  }
  ::tcflush(fd, TCIOFLUSH);
  fd_ = fd;
  return {};
}

std::string AutopilotLink::open() {
  close();
  parser_->status = mavlink_status_t{};
  frame_.clear();
  if (serial_) return open_serial();
  std::string e = udp_.bind(address_);
  if (!e.empty()) return e;
  fd_ = udp_.fd();
  return {};
}

void AutopilotLink::close() {
  if (serial_) {
    if (fd_ >= 0) ::close(fd_);
  } else {
    udp_.close();
  }
  fd_ = -1;
}

void AutopilotLink::fault(const char* why) {
  if (fd_ < 0) return;
  last_fault_ = why;
  ++counters_.faults;
  close();
  next_open_ns_ = 0;  // try again at the next maintain()
}

bool AutopilotLink::maintain(std::int64_t now_ns) {
  if (fd_ >= 0 || !serial_) return false;
  if (now_ns < next_open_ns_) return false;
  next_open_ns_ = now_ns + kReopenEveryNs;
  if (!open_serial().empty()) return false;
  ++counters_.reopens;
  last_fault_.clear();
  return true;
}

void AutopilotLink::deliver(std::int64_t arrival_ns, LinkSink& sink, bool whole_unit) {
  const mavlink_message_t& m = parser_->msg;
  if (whole_unit) sink.on_bytes(frame_.data(), frame_.size(), arrival_ns, nullptr, 0);
  LinkFrame f;
  f.msgid = m.msgid;
  f.sysid = m.sysid;
  f.compid = m.compid;
  f.crc_ok = true;
  switch (m.msgid) {
    case MAVLINK_MSG_ID_HEARTBEAT:
      f.heartbeat_type = mavlink_msg_heartbeat_get_type(&m);
      f.heartbeat_autopilot = mavlink_msg_heartbeat_get_autopilot(&m);
      break;
    case MAVLINK_MSG_ID_COMMAND_ACK:
      f.ack_command = mavlink_msg_command_ack_get_command(&m);
      f.ack_result = mavlink_msg_command_ack_get_result(&m);
      break;
    case MAVLINK_MSG_ID_TIMESYNC:
      f.tc1 = mavlink_msg_timesync_get_tc1(&m);
      f.ts1 = mavlink_msg_timesync_get_ts1(&m);
      break;
    case MAVLINK_MSG_ID_ATTITUDE: f.time_boot_ms = mavlink_msg_attitude_get_time_boot_ms(&m); break;
    case MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
      f.time_boot_ms = mavlink_msg_attitude_quaternion_get_time_boot_ms(&m);
      break;
    case MAVLINK_MSG_ID_LOCAL_POSITION_NED:
      f.time_boot_ms = mavlink_msg_local_position_ned_get_time_boot_ms(&m);
      break;
    default: break;
  }
  ++counters_.rx_frames;
  sink.on_frame(f, arrival_ns);
}

void AutopilotLink::on_byte(std::uint8_t b, std::int64_t arrival_ns, LinkSink& sink) {
  Parser& p = *parser_;
  const bool was_idle = p.idle();
  const std::uint8_t r = mavlink_frame_char_buffer(&p.rx, &p.status, b, &p.msg, &p.msg_status);
  if (was_idle && !p.idle()) frame_.clear();
  if (serial_ && frame_.size() < MAVLINK_MAX_PACKET_LEN) frame_.push_back(b);
  if (r == MAVLINK_FRAMING_INCOMPLETE) return;
  if (r == MAVLINK_FRAMING_OK) {
    deliver(arrival_ns, sink, serial_);
  } else {
    ++counters_.rx_bad;
    // A damaged frame still goes to the decoder (and the recording), which counts why.
    if (serial_) sink.on_bytes(frame_.data(), frame_.size(), arrival_ns, nullptr, 0);
  }
  frame_.clear();
}

void AutopilotLink::poll(LinkSink& sink, int max_reads) {
  for (int i = 0; i < max_reads && fd_ >= 0; ++i) {
    if (serial_) {
      const ssize_t n = ::read(fd_, rx_.data(), rx_.size());
      const std::int64_t t = mavlink::monotonic_now_ns();
      // A raw tty with VMIN = VTIME = 0 reads 0 bytes when there are none; a
      // hang-up shows as POLLHUP (the loop calls fault()) or EIO here.
      if (n == 0 || (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR))) return;
      if (n < 0) {
        fault(errno == EIO ? "input/output error (unplugged?)" : std::strerror(errno));
        return;
      }
      counters_.rx_bytes += static_cast<std::uint64_t>(n);
      for (ssize_t k = 0; k < n; ++k) on_byte(rx_[static_cast<std::size_t>(k)], t, sink);
    } else {
      mavlink::Datagram dg;
      if (!udp_.receive(rx_.data(), rx_.size(), dg)) return;
      counters_.rx_bytes += dg.size;
      std::memcpy(&peer_, &dg.from, sizeof peer_);
      peer_len_ = dg.from_len;
      sink.on_bytes(rx_.data(), dg.size, dg.arrival_ns,
                    reinterpret_cast<const sockaddr*>(&dg.from), dg.from_len);
      // A datagram holds whole frames.
      parser_->status.parse_state = MAVLINK_PARSE_STATE_IDLE;
      for (std::size_t k = 0; k < dg.size; ++k) on_byte(rx_[k], dg.arrival_ns, sink);
      parser_->status.parse_state = MAVLINK_PARSE_STATE_IDLE;
    }
  }
}

bool AutopilotLink::send(const std::uint8_t* data, std::size_t n) {
  if (fd_ < 0 || n == 0) {
    ++counters_.tx_dropped;
    return false;
  }
  if (serial_) {
    const ssize_t w = ::write(fd_, data, n);
    if (w != static_cast<ssize_t>(n)) {
      // A frame cut short is dropped whole by the autopilot's parser; a full
      // output buffer means the UART is slower than what we send.
      ++counters_.tx_dropped;
      if (w > 0) counters_.tx_bytes += static_cast<std::uint64_t>(w);
      return false;
    }
  } else {
    if (peer_len_ == 0 || !udp_.send_to(data, n, peer_)) {
      ++counters_.tx_dropped;
      return false;
    }
  }
  counters_.tx_bytes += n;
  ++counters_.tx_frames;
  return true;
}

}  // namespace slant::daemon
