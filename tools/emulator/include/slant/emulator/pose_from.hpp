#pragma once
// slant-emulator --pose-from udp:ADDR:PORT: the vehicle's pose from an
// autopilot's MAVLink stream (ATTITUDE_QUATERNION or ATTITUDE, and
// LOCAL_POSITION_NED, from system 1 component 1) instead of the scenario's
// flight. The scenario's frame is the autopilot's local NED frame and its
// ground datum the home altitude (z = 0). The port is bound; the streams are
// asked for (MAV_CMD_SET_MESSAGE_INTERVAL, 50 Hz) from the address they come
// from, until they arrive. A thread of its own receives; the emulator's
// casts ask for the pose at a flight time, which is the latest sample moved
// on by its velocity (at most 0.5 s), level at home before any sample came.
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "slant/sim/trajectory.hpp"

namespace slant::emulator {

class UdpPoseSource final : public sim::PoseOverride {
 public:
  // spec "udp:ADDR:PORT"; throws std::runtime_error (one line).
  explicit UdpPoseSource(const std::string& spec);
  ~UdpPoseSource() override;
  UdpPoseSource(const UdpPoseSource&) = delete;
  UdpPoseSource& operator=(const UdpPoseSource&) = delete;

  // The host time [ns] at which the model clock reads 0 (Emulator on_start).
  void set_host_start(std::int64_t host_start_ns) { host_start_ns_.store(host_start_ns); }
  sim::TruePose at(double t_s) const override;

  std::uint64_t attitude_samples() const { return attitude_samples_.load(); }
  std::uint64_t position_samples() const { return position_samples_.load(); }
  std::uint64_t requests() const { return requests_.load(); }
  std::uint16_t port() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  std::atomic<std::int64_t> host_start_ns_{0};
  std::atomic<std::uint64_t> attitude_samples_{0}, position_samples_{0}, requests_{0};
};

}  // namespace slant::emulator
