#include "slant/mavlink/sender.hpp"

#include <slant/mavlink.h>

#include <cstring>
#include <ctime>

namespace slant::mavlink {

// One frame being packed: a private mavlink_status_t carries this sender's
// sequence, protocol version and signing into the generated code.
struct Sender::Packer {
  Sender& sender;
  mavlink_status_t status{};
  mavlink_signing_t signing{};
  mavlink_message_t msg{};

  explicit Packer(Sender& s) : sender(s) {
    status.current_tx_seq = s.seq_;
    if (s.protocol_ == Protocol::kV1) {
      status.flags |= MAVLINK_STATUS_FLAG_OUT_MAVLINK1;
    } else if (s.signing_) {
      signing.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
      signing.link_id = s.link_id_;
      signing.timestamp = s.signing_timestamp_;
      std::memcpy(signing.secret_key, s.key_.data(), sizeof signing.secret_key);
      status.signing = &signing;
    }
  }

  bool v1() const { return sender.protocol_ == Protocol::kV1; }

  // Writes the packed frame out if it fits; commits sequence and signing clock.
  std::size_t finish(std::uint16_t frame_bytes, std::uint8_t* out, std::size_t capacity) {
    if (frame_bytes > capacity || out == nullptr) return 0;
    const std::uint16_t written = mavlink_msg_to_send_buffer(out, &msg);
    sender.seq_ = status.current_tx_seq;
    if (status.signing != nullptr) sender.signing_timestamp_ = signing.timestamp;
    return written;
  }
};

void Sender::enable_signing(const std::array<std::uint8_t, 32>& key, std::uint8_t link_id,
                            std::uint64_t timestamp_10us) {
  signing_ = true;
  key_ = key;
  link_id_ = link_id;
  signing_timestamp_ = timestamp_10us;
}

std::uint64_t signing_timestamp_now() {
  constexpr std::int64_t kEpoch2015 = 1420070400;  // 2015-01-01T00:00:00Z in Unix seconds
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  const std::int64_t since = ts.tv_sec - kEpoch2015;
  if (since < 0) return 0;
  return static_cast<std::uint64_t>(since) * 100'000u +
         static_cast<std::uint64_t>(ts.tv_nsec / 10'000);
}

std::size_t Sender::encode_heartbeat(std::uint8_t* out, std::size_t capacity, const Heartbeat& hb) {
  Packer p(*this);
  const auto n = mavlink_msg_heartbeat_pack_status(sysid_, compid_, &p.status, &p.msg, hb.type,
                                                   hb.autopilot, hb.base_mode, hb.custom_mode,
                                                   hb.system_status);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_attitude(std::uint8_t* out, std::size_t capacity,
                                    std::uint32_t time_boot_ms, float roll_rad, float pitch_rad,
                                    float yaw_rad, float rollspeed_rad_s, float pitchspeed_rad_s,
                                    float yawspeed_rad_s) {
  Packer p(*this);
  const auto n = mavlink_msg_attitude_pack_status(sysid_, compid_, &p.status, &p.msg, time_boot_ms,
                                                  roll_rad, pitch_rad, yaw_rad, rollspeed_rad_s,
                                                  pitchspeed_rad_s, yawspeed_rad_s);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_attitude_quaternion(std::uint8_t* out, std::size_t capacity,
                                               std::uint32_t time_boot_ms,
                                               const std::array<float, 4>& q_wxyz,
                                               float rollspeed_rad_s, float pitchspeed_rad_s,
                                               float yawspeed_rad_s) {
  Packer p(*this);
  const float no_offset[4] = {0.0f, 0.0f, 0.0f, 0.0f};  // "field not supported"
  const auto n = mavlink_msg_attitude_quaternion_pack_status(
      sysid_, compid_, &p.status, &p.msg, time_boot_ms, q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3],
      rollspeed_rad_s, pitchspeed_rad_s, yawspeed_rad_s, no_offset);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_local_position_ned(std::uint8_t* out, std::size_t capacity,
                                              std::uint32_t time_boot_ms, float x_m, float y_m,
                                              float z_m, float vx_m_s, float vy_m_s,
                                              float vz_m_s) {
  Packer p(*this);
  const auto n = mavlink_msg_local_position_ned_pack_status(
      sysid_, compid_, &p.status, &p.msg, time_boot_ms, x_m, y_m, z_m, vx_m_s, vy_m_s, vz_m_s);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_distance_sensor(std::uint8_t* out, std::size_t capacity,
                                           const DistanceSensor& ds) {
  Packer p(*this);
  const auto n = mavlink_msg_distance_sensor_pack_status(
      sysid_, compid_, &p.status, &p.msg, ds.time_boot_ms, ds.min_distance_cm, ds.max_distance_cm,
      ds.current_distance_cm, ds.type, ds.id, ds.orientation, ds.covariance_cm2,
      ds.horizontal_fov_rad, ds.vertical_fov_rad, ds.quaternion.data(), ds.signal_quality_pct);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_obstacle_distance(std::uint8_t* out, std::size_t capacity,
                                             const ObstacleDistance& od) {
  Packer p(*this);
  if (p.v1()) return 0;
  const auto n = mavlink_msg_obstacle_distance_pack_status(
      sysid_, compid_, &p.status, &p.msg, od.time_usec, od.sensor_type, od.distances_cm.data(),
      od.increment_deg, od.min_distance_cm, od.max_distance_cm, od.increment_deg_f,
      od.angle_offset_deg, od.frame);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_statustext(std::uint8_t* out, std::size_t capacity,
                                      std::uint8_t severity, std::string_view text) {
  Packer p(*this);
  // The field is 50 chars, NUL-terminated only when shorter.
  char field[MAVLINK_MSG_STATUSTEXT_FIELD_TEXT_LEN] = {};
  std::memcpy(field, text.data(), text.size() < sizeof field ? text.size() : sizeof field);
  const auto n = mavlink_msg_statustext_pack_status(sysid_, compid_, &p.status, &p.msg, severity,
                                                    field, 0, 0);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_obstacle_box(std::uint8_t* out, std::size_t capacity,
                                        const ObstacleBox& box) {
  Packer p(*this);
  if (p.v1()) return 0;
  const auto n = mavlink_msg_slant_obstacle_box_pack_status(
      sysid_, compid_, &p.status, &p.msg, box.time_usec, box.id, box.count, box.min_ned[0],
      box.min_ned[1], box.min_ned[2], box.max_ned[0], box.max_ned[1], box.max_ned[2],
      box.centroid_ned[0], box.centroid_ned[1], box.centroid_ned[2], box.hits, box.flags);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_gate(std::uint8_t* out, std::size_t capacity, const Gate& gate) {
  Packer p(*this);
  if (p.v1()) return 0;
  const auto n = mavlink_msg_slant_gate_pack_status(
      sysid_, compid_, &p.status, &p.msg, gate.time_usec, gate.id,
      static_cast<std::uint8_t>(gate.state), gate.left_ned[0], gate.left_ned[1], gate.left_ned[2],
      gate.right_ned[0], gate.right_ned[1], gate.right_ned[2], gate.center_ned[0],
      gate.center_ned[1], gate.center_ned[2], gate.normal_ne[0], gate.normal_ne[1], gate.width_m,
      gate.hits, gate.confidence, gate.waypoint_ned[0], gate.waypoint_ned[1], gate.waypoint_ned[2],
      gate.approach_yaw_rad);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_health(std::uint8_t* out, std::size_t capacity, const Health& health) {
  Packer p(*this);
  if (p.v1()) return 0;
  const auto n = mavlink_msg_slant_health_pack_status(
      sysid_, compid_, &p.status, &p.msg, health.time_usec, health.cycle_time_last_us,
      health.cycle_time_worst_us, health.deadline_misses, health.scans_processed,
      health.scans_dropped, health.nav_age_ms, health.boxes,
      static_cast<std::uint8_t>(health.scanner_state), health.flags, health.height_m);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_command_long(std::uint8_t* out, std::size_t capacity,
                                        std::uint8_t target_system,
                                        std::uint8_t target_component, std::uint16_t command,
                                        std::uint8_t confirmation,
                                        const std::array<float, 7>& params) {
  Packer p(*this);
  const auto n = mavlink_msg_command_long_pack_status(
      sysid_, compid_, &p.status, &p.msg, target_system, target_component, command, confirmation,
      params[0], params[1], params[2], params[3], params[4], params[5], params[6]);
  return p.finish(n, out, capacity);
}

std::size_t Sender::encode_timesync(std::uint8_t* out, std::size_t capacity, std::int64_t tc1,
                                    std::int64_t ts1) {
  Packer p(*this);
  const auto n = mavlink_msg_timesync_pack_status(sysid_, compid_, &p.status, &p.msg, tc1, ts1);
  return p.finish(n, out, capacity);
}

}  // namespace slant::mavlink
