#pragma once
// Encodes MAVLink frames into a caller's buffer with the generated
// mavlink_msg_*_pack_status + mavlink_msg_to_send_buffer, under one
// sysid/compid with its own sequence counter (no global channel state).
//
// Every encode_* returns the frame length in bytes, or 0 when nothing was
// encoded: the buffer is shorter than the frame (kMaxFrameBytes always
// suffices) or the message has no MAVLink 1 form (id > 255) and the sender
// speaks v1. The sequence number advances only when a frame is produced.
// No allocation, no I/O; not thread-safe (one Sender per sending thread).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "slant/mavlink/messages.hpp"

namespace slant::mavlink {

class Sender {
 public:
  Sender(std::uint8_t sysid, std::uint8_t compid, Protocol protocol = Protocol::kV2)
      : sysid_(sysid), compid_(compid), protocol_(protocol) {}

  std::uint8_t sysid() const { return sysid_; }
  std::uint8_t compid() const { return compid_; }
  Protocol protocol() const { return protocol_; }
  void set_protocol(Protocol protocol) { protocol_ = protocol; }
  std::uint8_t sequence() const { return seq_; }  // of the next frame
  void set_sequence(std::uint8_t seq) { seq_ = seq; }

  // Sign outgoing v2 frames (MAVLink 2 signing) with a 32-byte key.
  // `timestamp_10us` is the signing clock, 10 µs units since 2015-01-01 UTC;
  // it must only grow and advances by one per signed frame (see
  // signing_timestamp_now()).
  void enable_signing(const std::array<std::uint8_t, 32>& key, std::uint8_t link_id,
                      std::uint64_t timestamp_10us);
  void disable_signing() { signing_ = false; }

  std::size_t encode_heartbeat(std::uint8_t* out, std::size_t capacity, const Heartbeat& hb);
  // ATTITUDE: ZYX Euler angles of body FRD in NED [rad], body rates [rad/s].
  std::size_t encode_attitude(std::uint8_t* out, std::size_t capacity, std::uint32_t time_boot_ms,
                              float roll_rad, float pitch_rad, float yaw_rad,
                              float rollspeed_rad_s = 0.0f, float pitchspeed_rad_s = 0.0f,
                              float yawspeed_rad_s = 0.0f);
  // ATTITUDE_QUATERNION: q = (w, x, y, z), body FRD -> NED.
  std::size_t encode_attitude_quaternion(std::uint8_t* out, std::size_t capacity,
                                         std::uint32_t time_boot_ms,
                                         const std::array<float, 4>& q_wxyz,
                                         float rollspeed_rad_s = 0.0f,
                                         float pitchspeed_rad_s = 0.0f,
                                         float yawspeed_rad_s = 0.0f);
  // LOCAL_POSITION_NED [m], [m/s].
  std::size_t encode_local_position_ned(std::uint8_t* out, std::size_t capacity,
                                        std::uint32_t time_boot_ms, float x_m, float y_m,
                                        float z_m, float vx_m_s, float vy_m_s, float vz_m_s);
  std::size_t encode_distance_sensor(std::uint8_t* out, std::size_t capacity,
                                     const DistanceSensor& ds);
  std::size_t encode_obstacle_distance(std::uint8_t* out, std::size_t capacity,
                                       const ObstacleDistance& od);  // v2 only
  // STATUSTEXT; text longer than 50 bytes is cut at 50.
  std::size_t encode_statustext(std::uint8_t* out, std::size_t capacity, std::uint8_t severity,
                                std::string_view text);
  std::size_t encode_obstacle_box(std::uint8_t* out, std::size_t capacity,
                                  const ObstacleBox& box);                                  // v2
  std::size_t encode_gate(std::uint8_t* out, std::size_t capacity, const Gate& gate);      // v2
  std::size_t encode_health(std::uint8_t* out, std::size_t capacity, const Health& health);  // v2
  // COMMAND_LONG to target_system/target_component.
  std::size_t encode_command_long(std::uint8_t* out, std::size_t capacity,
                                  std::uint8_t target_system, std::uint8_t target_component,
                                  std::uint16_t command, std::uint8_t confirmation,
                                  const std::array<float, 7>& params);
  // TIMESYNC: tc1 = 0 asks, ts1 = the asker's clock [ns]; an answer echoes ts1
  // and puts the answerer's clock in tc1.
  std::size_t encode_timesync(std::uint8_t* out, std::size_t capacity, std::int64_t tc1,
                              std::int64_t ts1);

  // Shorthands for a FrameBuffer.
  std::size_t encode_attitude(FrameBuffer& out, std::uint32_t time_boot_ms, float roll_rad,
                              float pitch_rad, float yaw_rad, float rollspeed_rad_s = 0.0f,
                              float pitchspeed_rad_s = 0.0f, float yawspeed_rad_s = 0.0f) {
    return encode_attitude(out.data(), out.size(), time_boot_ms, roll_rad, pitch_rad, yaw_rad,
                           rollspeed_rad_s, pitchspeed_rad_s, yawspeed_rad_s);
  }
  std::size_t encode_local_position_ned(FrameBuffer& out, std::uint32_t time_boot_ms, float x_m,
                                        float y_m, float z_m, float vx_m_s, float vy_m_s,
                                        float vz_m_s) {
    return encode_local_position_ned(out.data(), out.size(), time_boot_ms, x_m, y_m, z_m, vx_m_s,
                                      vy_m_s, vz_m_s);
  }

  // Opaque to callers; public so the encoder helpers in sender.cpp can use it.
  struct Packer;

 private:
  std::uint8_t sysid_;
  std::uint8_t compid_;
  Protocol protocol_;
  std::uint8_t seq_ = 0;
  bool signing_ = false;
  std::uint8_t link_id_ = 0;
  std::uint64_t signing_timestamp_ = 0;
  std::array<std::uint8_t, 32> key_{};
};

// The MAVLink signing clock now (10 µs units since 2015-01-01 UTC), from the
// host's real-time clock.
std::uint64_t signing_timestamp_now();

}  // namespace slant::mavlink
