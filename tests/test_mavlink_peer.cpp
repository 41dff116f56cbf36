// The C++ side of the pymavlink interoperability test (mavlink_interop.py).
//
//   test_mavlink_peer receive COUNT [KEY_HEX]
//     binds 127.0.0.1:0, prints "port <n>", decodes COUNT datagrams (10 s at
//     most) with NavDecoder (source 1/1; with KEY_HEX, signing required) and
//     prints one line per sample and the drop counters at the end:
//       attitude <t_ns> <arrival_ns> <qw> <qx> <qy> <qz>
//       position <t_ns> <arrival_ns> <x> <y> <z> <vx> <vy> <vz>
//       counters datagrams=<n> attitude=<n> position=<n> ignored=<n> <reason>=<n>...
//   test_mavlink_peer send HOST:PORT
//     sends the output messages with fixed values (see below) as one datagram
//     each and prints "sent <n>".
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "slant/mavlink/nav_decoder.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/mavlink/udp.hpp"

namespace mav = slant::mavlink;

namespace {

int usage() {
  std::fprintf(stderr, "usage: test_mavlink_peer receive COUNT [KEY_HEX] | send HOST:PORT\n");
  return 2;
}

int receive(int count, const char* key_hex) {
  mav::NavDecoderConfig config;
  if (key_hex != nullptr) {
    if (std::strlen(key_hex) != 64) return usage();
    std::array<std::uint8_t, 32> key{};
    for (std::size_t i = 0; i < key.size(); ++i) {
      const std::string byte(key_hex + 2 * i, 2);
      key[i] = static_cast<std::uint8_t>(std::strtoul(byte.c_str(), nullptr, 16));
    }
    config.signing_key = key;
  }
  mav::NavDecoder decoder(config);
  mav::UdpSocket socket;
  const std::string error = socket.bind("127.0.0.1:0");
  if (!error.empty()) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  std::printf("port %u\n", static_cast<unsigned>(socket.local_port()));
  std::fflush(stdout);

  std::array<std::uint8_t, 65536> buffer{};
  mav::NavBatch batch;
  const std::int64_t deadline = mav::monotonic_now_ns() + 10'000'000'000;
  int received = 0;
  while (received < count && mav::monotonic_now_ns() < deadline) {
    if (!socket.wait_readable(100)) continue;
    mav::Datagram d;
    while (received < count && socket.receive(buffer.data(), buffer.size(), d)) {
      ++received;
      decoder.feed(buffer.data(), d.size, d.arrival_ns, reinterpret_cast<const sockaddr*>(&d.from),
                   d.from_len, batch);
      for (int i = 0; i < batch.attitude_count; ++i) {
        const auto& a = batch.attitude[static_cast<std::size_t>(i)];
        std::printf("attitude %lld %lld %.9g %.9g %.9g %.9g\n", static_cast<long long>(a.t_ns),
                    static_cast<long long>(d.arrival_ns), a.q_ned_body.w(), a.q_ned_body.x(),
                    a.q_ned_body.y(), a.q_ned_body.z());
      }
      for (int i = 0; i < batch.position_count; ++i) {
        const auto& p = batch.position[static_cast<std::size_t>(i)];
        std::printf("position %lld %lld %.9g %.9g %.9g %.9g %.9g %.9g\n",
                    static_cast<long long>(p.t_ns), static_cast<long long>(d.arrival_ns),
                    p.p_ned.x(), p.p_ned.y(), p.p_ned.z(), p.v_ned.x(), p.v_ned.y(), p.v_ned.z());
      }
    }
  }
  const auto& c = decoder.counters();
  std::printf("counters datagrams=%llu attitude=%llu position=%llu ignored=%llu",
              static_cast<unsigned long long>(c.datagrams),
              static_cast<unsigned long long>(c.attitude),
              static_cast<unsigned long long>(c.position),
              static_cast<unsigned long long>(c.ignored));
  for (std::size_t r = 0; r < c.dropped.size(); ++r) {
    std::string name = mav::to_string(static_cast<mav::NavDrop>(r));
    for (char& ch : name) {
      if (ch == ' ') ch = '_';
    }
    std::printf(" %s=%llu", name.c_str(), static_cast<unsigned long long>(c.dropped[r]));
  }
  std::printf("\n");
  return received == count ? 0 : 1;
}

int send(const std::string& to_text) {
  sockaddr_storage to{};
  bool port_given = false;
  if (!mav::parse_udp_address(to_text, to, port_given) || !port_given) return usage();
  mav::UdpSocket socket;
  const std::string error = socket.open_unbound(to.ss_family == AF_INET6);
  if (!error.empty()) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  mav::Sender sender(1, 191);
  sender.set_sequence(3);
  mav::FrameBuffer buf{};
  int sent = 0;
  const auto emit = [&](std::size_t n) {
    if (n > 0 && socket.send_to(buf.data(), n, to)) ++sent;
  };

  // 1: DISTANCE_SENSOR as in the spec's test vector.
  mav::DistanceSensor ds;
  ds.time_boot_ms = 123456;
  ds.min_distance_cm = 10;
  ds.max_distance_cm = 3000;
  ds.current_distance_cm = 1234;
  emit(sender.encode_distance_sensor(buf.data(), buf.size(), ds));
  // 2: DISTANCE_SENSOR with the extensions set.
  ds.current_distance_cm = 250;
  ds.horizontal_fov_rad = 0.5f;
  ds.vertical_fov_rad = 0.25f;
  ds.signal_quality_pct = 80;
  emit(sender.encode_distance_sensor(buf.data(), buf.size(), ds));
  // 3: SLANT_GATE.
  mav::Gate gate;
  gate.time_usec = 1'234'567'890'123ULL;
  gate.id = 7;
  gate.state = mav::GateState::kConfirmed;
  gate.left_ned = {20.5f, -3.0f, 0.25f};
  gate.right_ned = {20.5f, 3.0f, 0.25f};
  gate.center_ned = {20.5f, 0.0f, -3.0f};
  gate.normal_ne = {1.0f, 0.0f};
  gate.width_m = 6.0f;
  gate.hits = 64;
  gate.confidence = 0.75f;
  gate.waypoint_ned = {20.5f, 0.0f, -3.0f};
  gate.approach_yaw_rad = 0.125f;
  emit(sender.encode_gate(buf.data(), buf.size(), gate));
  // 4: SLANT_OBSTACLE_BOX.
  mav::ObstacleBox box;
  box.time_usec = 42;
  box.id = 11;
  box.count = 2;
  box.min_ned = {20.0f, -3.5f, -6.0f};
  box.max_ned = {21.0f, -2.5f, -0.5f};
  box.centroid_ned = {20.5f, -3.0f, -3.0f};
  box.hits = 33;
  box.flags = mav::kBoxGatePillar;
  emit(sender.encode_obstacle_box(buf.data(), buf.size(), box));
  // 5: SLANT_HEALTH.
  mav::Health health;
  health.time_usec = 1'000'000;
  health.cycle_time_last_us = 2100;
  health.cycle_time_worst_us = 8800;
  health.deadline_misses = 1;
  health.scans_processed = 400;
  health.scans_dropped = 2;
  health.nav_age_ms = 15;
  health.boxes = 2;
  health.scanner_state = mav::ScannerState::kStreaming;
  health.flags = mav::kHealthHeightValid | mav::kHealthNavOk | mav::kHealthScannerOk;
  health.height_m = 3.5f;
  emit(sender.encode_health(buf.data(), buf.size(), health));
  // 6: HEARTBEAT of a companion computer.
  emit(sender.encode_heartbeat(buf.data(), buf.size(), mav::Heartbeat{}));
  // 7: OBSTACLE_DISTANCE.
  mav::ObstacleDistance od;
  od.time_usec = 77;
  od.distances_cm.fill(mav::ObstacleDistance::kUnknown);
  for (std::size_t i = 30; i < 42; ++i) od.distances_cm[i] = static_cast<std::uint16_t>(500 + i);
  od.increment_deg = 5;
  od.min_distance_cm = 10;
  od.max_distance_cm = 3000;
  od.angle_offset_deg = -90.0f;
  emit(sender.encode_obstacle_distance(buf.data(), buf.size(), od));
  // 8: STATUSTEXT.
  emit(sender.encode_statustext(buf.data(), buf.size(), mav::kMavSeverityInfo,
                                "slant: gate confirmed"));
  std::printf("sent %d\n", sent);
  return sent == 8 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 3 && std::strcmp(argv[1], "receive") == 0) {
    return receive(std::atoi(argv[2]), argc >= 4 ? argv[3] : nullptr);
  }
  if (argc == 3 && std::strcmp(argv[1], "send") == 0) return send(argv[2]);
  return usage();
}
