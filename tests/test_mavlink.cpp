// MAVLink codec (specs/mavlink.md): encoders against the spec's byte-exact
// vectors, the navigation decoder, the boot-clock mapper.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "slant/mavlink/sender.hpp"

using slant::mavlink::FrameBuffer;
using slant::mavlink::Protocol;
using slant::mavlink::Sender;

namespace {

std::vector<std::uint8_t> hex(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::uint8_t> bytes;
  std::string byte;
  while (in >> byte) bytes.push_back(static_cast<std::uint8_t>(std::stoul(byte, nullptr, 16)));
  return bytes;
}

std::vector<std::uint8_t> frame(const FrameBuffer& buffer, std::size_t n) {
  return {buffer.begin(), buffer.begin() + static_cast<long>(n)};
}

const std::string kHeartbeatV2 = "fd 09 00 00 ef 01 02 00 00 00 05 00 00 00 02 03 59 03 03 2e 73";
const std::string kHeartbeatV1 = "fe 09 ef 01 02 00 05 00 00 00 02 03 59 03 03 1f 50";
const std::string kAttitude =
    "fd 1c 00 00 00 01 01 1e 00 00 40 e2 01 00 cd cc cc 3d cd cc 4c be 00 00 c0 3f 0a d7 23 3c "
    "0a d7 a3 3c 8f c2 f5 bc a2 78";
const std::string kLocalPosition =
    "fd 1c 00 00 01 01 01 20 00 00 40 e2 01 00 00 00 80 3f 00 00 00 40 00 00 20 c1 00 00 00 3f "
    "00 00 00 00 00 00 80 be 39 d5";
const std::string kDistanceSensor =
    "fd 0e 00 00 03 01 bf 84 00 00 40 e2 01 00 0a 00 b8 0b d2 04 00 00 19 ff a9 af";

slant::mavlink::Heartbeat vector_heartbeat() {
  slant::mavlink::Heartbeat hb;
  hb.type = 2;       // MAV_TYPE_QUADROTOR
  hb.autopilot = 3;  // MAV_AUTOPILOT_ARDUPILOTMEGA
  hb.base_mode = 0x59;
  hb.custom_mode = 5;
  hb.system_status = 3;  // MAV_STATE_STANDBY
  return hb;
}

}  // namespace

TEST_CASE("mavlink encoders reproduce the spec's test vectors") {
  FrameBuffer buf{};
  SECTION("HEARTBEAT v2") {
    Sender sender(1, 2);
    sender.set_sequence(239);
    const auto n = sender.encode_heartbeat(buf.data(), buf.size(), vector_heartbeat());
    CHECK(frame(buf, n) == hex(kHeartbeatV2));
    CHECK(sender.sequence() == 240);
  }
  SECTION("HEARTBEAT v1") {
    Sender sender(1, 2, Protocol::kV1);
    sender.set_sequence(239);
    const auto n = sender.encode_heartbeat(buf.data(), buf.size(), vector_heartbeat());
    CHECK(frame(buf, n) == hex(kHeartbeatV1));
  }
  SECTION("ATTITUDE then LOCAL_POSITION_NED, sequence 0 then 1") {
    Sender sender(1, 1);
    auto n = sender.encode_attitude(buf, 123456u, 0.1f, -0.2f, 1.5f, 0.01f, 0.02f, -0.03f);
    CHECK(frame(buf, n) == hex(kAttitude));
    n = sender.encode_local_position_ned(buf, 123456u, 1.0f, 2.0f, -10.0f, 0.5f, 0.0f, -0.25f);
    CHECK(frame(buf, n) == hex(kLocalPosition));
  }
  SECTION("DISTANCE_SENSOR, payload trimmed to 14 bytes") {
    Sender sender(1, 191);
    sender.set_sequence(3);
    slant::mavlink::DistanceSensor ds;
    ds.time_boot_ms = 123456;
    ds.min_distance_cm = 10;
    ds.max_distance_cm = 3000;
    ds.current_distance_cm = 1234;
    const auto n = sender.encode_distance_sensor(buf.data(), buf.size(), ds);
    CHECK(frame(buf, n) == hex(kDistanceSensor));
  }
}

TEST_CASE("mavlink encoder refuses a short buffer and v1-less messages") {
  Sender sender(1, 1);
  std::uint8_t small[20];
  CHECK(sender.encode_attitude(small, sizeof small, 1u, 0.1f, 0.2f, 0.3f) == 0);  // needs 26
  CHECK(sender.sequence() == 0);  // nothing sent, sequence unchanged
  FrameBuffer buf{};
  Sender v1(1, 1, Protocol::kV1);
  CHECK(v1.encode_gate(buf.data(), buf.size(), {}) == 0);
  CHECK(v1.encode_obstacle_box(buf.data(), buf.size(), {}) == 0);
  CHECK(v1.encode_obstacle_distance(buf.data(), buf.size(), {}) == 0);
  CHECK(v1.encode_health(buf.data(), buf.size(), {}) == 0);
  // ATTITUDE has a v1 form: 6 header + 28 payload + 2 crc.
  CHECK(v1.encode_attitude(buf, 1u, 0.0f, 0.0f, 0.0f) == 36);
  CHECK(buf[0] == 0xfe);
  // The sequence wraps at 256.
  Sender wrap(1, 1);
  wrap.set_sequence(255);
  CHECK(wrap.encode_attitude(buf, 1u, 0.0f, 0.0f, 0.0f) > 0);
  CHECK(buf[4] == 255);
  CHECK(wrap.sequence() == 0);
}
