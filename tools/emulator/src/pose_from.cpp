#include "slant/emulator/pose_from.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "slant/mavlink/autopilot.hpp"
#include "slant/mavlink/nav_decoder.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/mavlink/udp.hpp"
#include "slant/sim/simulator.hpp"

namespace slant::emulator {

struct UdpPoseSource::Impl {
  mavlink::UdpSocket socket;
  std::unique_ptr<mavlink::NavDecoder> decoder;
  mavlink::StreamRequester streams{50.0, 1, 1};
  mavlink::Sender sender{255, 190};  // a companion's identity, as MAVProxy's
  sockaddr_storage peer{};
  bool have_peer = false;
  std::thread thread;
  std::atomic<bool> stop{false};

  mutable std::mutex mu;
  bool have_attitude = false, have_position = false;
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  std::int64_t t_position_ns = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
};

UdpPoseSource::UdpPoseSource(const std::string& spec) : impl_(std::make_unique<Impl>()) {
  if (spec.rfind("udp:", 0) != 0) {
    throw std::runtime_error("--pose-from: '" + spec + "' is not udp:ADDR:PORT");
  }
  Impl& m = *impl_;
  const std::string e = m.socket.bind(spec.substr(4));
  if (!e.empty()) throw std::runtime_error("--pose-from: " + e);
  mavlink::NavDecoderConfig nc;
  nc.sources = {mavlink::NavSource{1, 1}};
  m.decoder = std::make_unique<mavlink::NavDecoder>(nc);
  m.thread = std::thread([this] {
    Impl& s = *impl_;
    std::vector<std::uint8_t> buffer(65536);
    mavlink::NavBatch batch;
    mavlink::FrameBuffer frame{};
    while (!s.stop.load()) {
      const std::int64_t now = mavlink::monotonic_now_ns();
      mavlink::StreamRequester::Request r;
      if (s.have_peer && s.streams.next_request(now, r)) {
        const std::array<float, 7> params{static_cast<float>(r.msgid), r.interval_us, 0, 0, 0,
                                          0, 0};
        const std::size_t n = s.sender.encode_command_long(
            frame.data(), frame.size(), 1, 1, mavlink::kMavCmdSetMessageInterval, 0, params);
        if (n) s.socket.send_to(frame.data(), n, s.peer);
        requests_.fetch_add(1);
      }
      if (!s.socket.wait_readable(20)) continue;
      mavlink::Datagram dg;
      while (s.socket.receive(buffer.data(), buffer.size(), dg)) {
        s.peer = dg.from;
        s.have_peer = true;
        s.decoder->feed(buffer.data(), dg.size, dg.arrival_ns,
                        reinterpret_cast<const sockaddr*>(&dg.from), dg.from_len, batch);
        std::lock_guard<std::mutex> lock(s.mu);
        for (int i = 0; i < batch.attitude_count; ++i) {
          s.q = batch.attitude[static_cast<std::size_t>(i)].q_ned_body;
          s.have_attitude = true;
          attitude_samples_.fetch_add(1);
          s.streams.on_message(mavlink::kMsgIdAttitudeQuaternion, 0, dg.arrival_ns);
        }
        for (int i = 0; i < batch.position_count; ++i) {
          const slant::PositionSample& ps = batch.position[static_cast<std::size_t>(i)];
          s.p = ps.p_ned;
          s.v = ps.v_ned;
          s.t_position_ns = ps.t_ns;
          s.have_position = true;
          position_samples_.fetch_add(1);
          s.streams.on_message(mavlink::kMsgIdLocalPositionNed, 0, dg.arrival_ns);
        }
      }
    }
  });
}

UdpPoseSource::~UdpPoseSource() {
  impl_->stop.store(true);
  if (impl_->thread.joinable()) impl_->thread.join();
}

std::uint16_t UdpPoseSource::port() const { return impl_->socket.local_port(); }

sim::TruePose UdpPoseSource::at(double t_s) const {
  const Impl& m = *impl_;
  const std::int64_t host_ns = host_start_ns_.load() + sim::Simulator::kFlightStartNs +
                               static_cast<std::int64_t>(std::llround(t_s * 1e9));
  sim::TruePose pose;
  std::lock_guard<std::mutex> lock(m.mu);
  if (m.have_position) {
    const double dt =
        std::clamp(static_cast<double>(host_ns - m.t_position_ns) * 1e-9, -0.5, 0.5);
    pose.p_ned = m.p + dt * m.v;
    pose.v_ned = m.v;
  }
  if (m.have_attitude) {
    // ZYX Euler angles of the body (FRD) in NED.
    const Eigen::Matrix3d R = m.q.toRotationMatrix();
    pose.roll_rad = std::atan2(R(2, 1), R(2, 2));
    pose.pitch_rad = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
    pose.yaw_rad = std::atan2(R(1, 0), R(0, 0));
  }
  return pose;
}

}  // namespace slant::emulator
