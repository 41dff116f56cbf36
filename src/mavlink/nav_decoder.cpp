#include "slant/mavlink/nav_decoder.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <slant/mavlink.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace slant::mavlink {

struct NavDecoder::State {
  mavlink_message_t rx{};  // frame being assembled
  mavlink_status_t status{};
  mavlink_message_t msg{};  // last complete frame
  mavlink_status_t msg_status{};
  mavlink_signing_t signing{};
  mavlink_signing_streams_t streams{};
};

namespace {

bool finite_all(std::initializer_list<float> values) {
  for (float v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

bool idle(const mavlink_status_t& status) {
  return status.parse_state == MAVLINK_PARSE_STATE_IDLE ||
         status.parse_state == MAVLINK_PARSE_STATE_UNINIT;
}

}  // namespace

const char* to_string(NavDrop reason) {
  switch (reason) {
    case NavDrop::kNotMavlink: return "not mavlink";
    case NavDrop::kTruncated: return "truncated frame";
    case NavDrop::kBadCrc: return "bad crc";
    case NavDrop::kUnknownMessage: return "unknown message";
    case NavDrop::kWrongSource: return "wrong source";
    case NavDrop::kBadValue: return "bad value";
    case NavDrop::kSignature: return "signature";
    case NavDrop::kOverflow: return "too many samples in one datagram";
    case NavDrop::kCount: break;
  }
  return "?";
}

std::uint64_t NavCounters::total_dropped() const {
  std::uint64_t sum = 0;
  for (auto n : dropped) sum += n;
  return sum;
}

bool parse_udp_address(const std::string& text, sockaddr_storage& address, bool& port_given) {
  address = {};
  port_given = false;
  std::string host = text;
  std::string port;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string::npos) return false;
    host = text.substr(1, close - 1);
    const std::string rest = text.substr(close + 1);
    if (!rest.empty()) {
      if (rest.front() != ':' || rest.size() < 2) return false;
      port = rest.substr(1);
    }
  } else if (std::count(text.begin(), text.end(), ':') == 1) {
    const auto colon = text.find(':');
    host = text.substr(0, colon);
    port = text.substr(colon + 1);
    if (port.empty()) return false;
  }
  std::uint16_t port_number = 0;
  if (!port.empty()) {
    unsigned long value = 0;
    for (char c : port) {
      if (c < '0' || c > '9') return false;
      value = value * 10 + static_cast<unsigned long>(c - '0');
      if (value > 65535) return false;
    }
    port_number = static_cast<std::uint16_t>(value);
    port_given = true;
  }
  auto* v4 = reinterpret_cast<sockaddr_in*>(&address);
  if (inet_pton(AF_INET, host.c_str(), &v4->sin_addr) == 1) {
    v4->sin_family = AF_INET;
    v4->sin_port = htons(port_number);
    return true;
  }
  address = {};
  auto* v6 = reinterpret_cast<sockaddr_in6*>(&address);
  if (inet_pton(AF_INET6, host.c_str(), &v6->sin6_addr) == 1) {
    v6->sin6_family = AF_INET6;
    v6->sin6_port = htons(port_number);
    return true;
  }
  return false;
}

NavDecoder::NavDecoder(const NavDecoderConfig& config)
    : config_(config), state_(std::make_unique<State>()) {
  if (config.sources.empty() || config.sources.size() > kMaxSources) {
    throw std::invalid_argument("navigation input: between 1 and 8 sources (sysid/compid) needed");
  }
  for (const NavSource& source : config.sources) sources_[source_count_++] = source;
  for (auto& clock : clocks_) clock = BootClockMapper(config.clock);
  if (!config.source_address.empty()) {
    if (!parse_udp_address(config.source_address, address_, check_port_)) {
      throw std::invalid_argument("navigation input: source address '" + config.source_address +
                                  "' is not IP, IP:PORT or [IPv6]:PORT");
    }
    check_address_ = true;
  }
  if (config.signing_key) {
    State& s = *state_;
    std::memcpy(s.signing.secret_key, config.signing_key->data(), sizeof s.signing.secret_key);
    s.signing.timestamp = 0;  // the first frame of each stream sets it
    s.signing.accept_unsigned_callback = nullptr;
    s.status.signing = &s.signing;
    s.status.signing_streams = &s.streams;
  }
}

NavDecoder::~NavDecoder() = default;

int NavDecoder::source_index(std::uint8_t sysid, std::uint8_t compid) const {
  for (std::size_t i = 0; i < source_count_; ++i) {
    if (sources_[i].sysid == sysid && (sources_[i].compid == 0 || sources_[i].compid == compid)) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

bool NavDecoder::address_matches(const sockaddr* from, socklen_t from_len) const {
  if (from == nullptr) return true;  // caller did not say; nothing to check
  if (address_.ss_family == AF_INET) {
    const auto& want = reinterpret_cast<const sockaddr_in&>(address_);
    if (from->sa_family == AF_INET && from_len >= static_cast<socklen_t>(sizeof(sockaddr_in))) {
      const auto& got = reinterpret_cast<const sockaddr_in&>(*from);
      return got.sin_addr.s_addr == want.sin_addr.s_addr &&
             (!check_port_ || got.sin_port == want.sin_port);
    }
    if (from->sa_family == AF_INET6 && from_len >= static_cast<socklen_t>(sizeof(sockaddr_in6))) {
      // An IPv4 peer seen through a dual-stack socket: ::ffff:a.b.c.d
      const auto& got = reinterpret_cast<const sockaddr_in6&>(*from);
      return IN6_IS_ADDR_V4MAPPED(&got.sin6_addr) &&
             std::memcmp(&got.sin6_addr.s6_addr[12], &want.sin_addr, 4) == 0 &&
             (!check_port_ || got.sin6_port == want.sin_port);
    }
    return false;
  }
  const auto& want = reinterpret_cast<const sockaddr_in6&>(address_);
  if (from->sa_family != AF_INET6 || from_len < static_cast<socklen_t>(sizeof(sockaddr_in6))) {
    return false;
  }
  const auto& got = reinterpret_cast<const sockaddr_in6&>(*from);
  return std::memcmp(&got.sin6_addr, &want.sin6_addr, sizeof want.sin6_addr) == 0 &&
         (!check_port_ || got.sin6_port == want.sin6_port);
}

int NavDecoder::feed(const std::uint8_t* data, std::size_t size, std::int64_t arrival_ns,
                     const sockaddr* from, socklen_t from_len, NavBatch& out) {
  out.clear();
  ++counters_.datagrams;
  if (check_address_ && !address_matches(from, from_len)) {
    drop(NavDrop::kWrongSource);
    return 0;
  }
  State& s = *state_;
  // A datagram holds whole frames: never carry a partial frame into the next.
  s.status.parse_state = MAVLINK_PARSE_STATE_IDLE;
  int frames = 0;
  std::size_t frame_start = 0;
  std::size_t last_frame_end = 0;
  for (std::size_t i = 0; i < size; ++i) {
    const bool was_idle = idle(s.status);
    const std::uint8_t result =
        mavlink_frame_char_buffer(&s.rx, &s.status, data[i], &s.msg, &s.msg_status);
    if (was_idle && !idle(s.status)) frame_start = i;
    if (result == MAVLINK_FRAMING_INCOMPLETE) continue;
    ++frames;
    last_frame_end = i + 1;
    if (result == MAVLINK_FRAMING_OK) {
      ++counters_.frames_ok;
      handle_frame(source_index(s.msg.sysid, s.msg.compid), arrival_ns, out);
    } else if (result == MAVLINK_FRAMING_BAD_SIGNATURE) {
      drop(NavDrop::kSignature);
    } else if (mavlink_get_msg_entry(s.msg.msgid) == nullptr) {
      drop(NavDrop::kUnknownMessage);
    } else {
      drop(NavDrop::kBadCrc);
    }
  }
  const bool ends_inside_frame = !idle(s.status);
  if (ends_inside_frame && frame_start == last_frame_end) {
    drop(NavDrop::kTruncated);  // the datagram's last frame is cut short
  } else if (frames == 0) {
    drop(NavDrop::kNotMavlink);
  }
  s.status.parse_state = MAVLINK_PARSE_STATE_IDLE;
  return out.attitude_count + out.position_count;
}

void NavDecoder::handle_frame(int source, std::int64_t arrival_ns, NavBatch& out) {
  const mavlink_message_t& msg = state_->msg;
  if (source < 0) {
    drop(NavDrop::kWrongSource);
    return;
  }
  BootClockMapper& clock = clocks_[static_cast<std::size_t>(source)];
  const auto stamp = [&](std::uint32_t time_boot_ms) {
    const std::uint64_t resets_before = clock.resets();
    const std::int64_t t_ns = clock.map(arrival_ns, time_boot_ms);
    counters_.clock_resets += clock.resets() - resets_before;
    if (use_boot_offset_) return static_cast<std::int64_t>(time_boot_ms) * 1'000'000 + boot_offset_ns_;
    return t_ns;
  };
  const double max_angle = config_.max_abs_angle_rad;
  // Both attitude messages end the same way: a sample, unless the batch is full.
  const auto add_attitude = [&](std::uint32_t time_boot_ms, const Eigen::Quaterniond& q) {
    if (out.attitude_count == NavBatch::kCapacity) {
      drop(NavDrop::kOverflow);
      return;
    }
    AttitudeSample& sample = out.attitude[static_cast<std::size_t>(out.attitude_count++)];
    sample.t_ns = stamp(time_boot_ms);
    sample.q_ned_body = q;
    ++counters_.attitude;
  };

  if (msg.msgid == MAVLINK_MSG_ID_ATTITUDE && config_.use_attitude) {
    mavlink_attitude_t a;
    mavlink_msg_attitude_decode(&msg, &a);
    if (!finite_all({a.roll, a.pitch, a.yaw, a.rollspeed, a.pitchspeed, a.yawspeed}) ||
        std::fabs(a.roll) > max_angle || std::fabs(a.pitch) > max_angle ||
        std::fabs(a.yaw) > 2.0 * max_angle) {
      drop(NavDrop::kBadValue);
      return;
    }
    add_attitude(a.time_boot_ms, quaternion_from_euler(a.roll, a.pitch, a.yaw));
  } else if (msg.msgid == MAVLINK_MSG_ID_ATTITUDE_QUATERNION && config_.use_attitude_quaternion) {
    mavlink_attitude_quaternion_t a;
    mavlink_msg_attitude_quaternion_decode(&msg, &a);
    if (!finite_all({a.q1, a.q2, a.q3, a.q4, a.rollspeed, a.pitchspeed, a.yawspeed})) {
      drop(NavDrop::kBadValue);
      return;
    }
    Eigen::Quaterniond q(a.q1, a.q2, a.q3, a.q4);  // w, x, y, z
    if (std::fabs(q.norm() - 1.0) > config_.max_quaternion_norm_error) {
      drop(NavDrop::kBadValue);
      return;
    }
    add_attitude(a.time_boot_ms, q.normalized());
  } else if (msg.msgid == MAVLINK_MSG_ID_LOCAL_POSITION_NED && config_.use_local_position) {
    mavlink_local_position_ned_t p;
    mavlink_msg_local_position_ned_decode(&msg, &p);
    const Eigen::Vector3d p_ned(p.x, p.y, p.z);
    const Eigen::Vector3d v_ned(p.vx, p.vy, p.vz);
    if (!finite_all({p.x, p.y, p.z, p.vx, p.vy, p.vz}) ||
        p_ned.cwiseAbs().maxCoeff() > config_.max_abs_position_m ||
        v_ned.norm() > config_.max_speed_m_s) {
      drop(NavDrop::kBadValue);
      return;
    }
    if (out.position_count == NavBatch::kCapacity) {
      drop(NavDrop::kOverflow);
      return;
    }
    PositionSample& sample = out.position[static_cast<std::size_t>(out.position_count++)];
    sample.t_ns = stamp(p.time_boot_ms);
    sample.p_ned = p_ned;
    sample.v_ned = v_ned;
    ++counters_.position;
  } else {
    ++counters_.ignored;
  }
}

}  // namespace slant::mavlink
