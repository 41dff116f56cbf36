// MAVLink codec (specs/mavlink.md): encoders against the spec's byte-exact
// vectors, the navigation decoder, the boot-clock mapper.
#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <new>
#include <cstdint>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <slant/mavlink.h>  // generated: to decode what the encoders made

#include "slant/mavlink/clock_mapper.hpp"
#include "slant/mavlink/nav_decoder.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/mavlink/udp.hpp"

#include "counting_new.hpp"  // counts heap allocations (g_allocations)

using slant::mavlink::BootClockMapper;
using slant::mavlink::FrameBuffer;
using slant::mavlink::NavBatch;
using slant::mavlink::NavDecoder;
using slant::mavlink::NavDecoderConfig;
using slant::mavlink::NavDrop;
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

namespace {

constexpr std::int64_t kArrival = 7'000'000'000;  // some host time [ns]

// Parses one frame with the generated code (independent of NavDecoder).
mavlink_message_t parse_one(const FrameBuffer& buf, std::size_t n) {
  mavlink_message_t rx{}, msg{};
  mavlink_status_t status{}, out_status{};
  std::uint8_t result = MAVLINK_FRAMING_INCOMPLETE;
  for (std::size_t i = 0; i < n; ++i) {
    result = mavlink_frame_char_buffer(&rx, &status, buf[i], &msg, &out_status);
  }
  REQUIRE(result == MAVLINK_FRAMING_OK);
  return msg;
}

std::vector<std::uint8_t> attitude_frame(Sender& sender, std::uint32_t t_ms, float roll,
                                         float pitch, float yaw) {
  FrameBuffer buf{};
  const auto n = sender.encode_attitude(buf, t_ms, roll, pitch, yaw, 0.0f, 0.0f, 0.0f);
  return frame(buf, n);
}

std::vector<std::uint8_t> position_frame(Sender& sender, std::uint32_t t_ms, float x, float y,
                                         float z, float vx, float vy, float vz) {
  FrameBuffer buf{};
  const auto n = sender.encode_local_position_ned(buf, t_ms, x, y, z, vx, vy, vz);
  return frame(buf, n);
}

int feed(NavDecoder& decoder, const std::vector<std::uint8_t>& bytes, NavBatch& batch,
         std::int64_t arrival_ns = kArrival) {
  return decoder.feed(bytes.data(), bytes.size(), arrival_ns, batch);
}

}  // namespace

TEST_CASE("mavlink decoder decodes the spec's ATTITUDE and LOCAL_POSITION_NED vectors") {
  NavDecoder decoder;  // source sysid 1 compid 1
  NavBatch batch;
  REQUIRE(feed(decoder, hex(kAttitude), batch) == 1);
  REQUIRE(batch.attitude_count == 1);
  const auto expected = slant::quaternion_from_euler(0.1f, -0.2f, 1.5f);
  CHECK(batch.attitude[0].q_ned_body.angularDistance(expected) < 1e-9);
  // First sample of the source: the offset is its own arrival, so t = arrival.
  CHECK(batch.attitude[0].t_ns == kArrival);

  REQUIRE(feed(decoder, hex(kLocalPosition), batch, kArrival + 1'000'000) == 1);
  REQUIRE(batch.position_count == 1);
  CHECK(batch.position[0].p_ned.x() == 1.0);
  CHECK(batch.position[0].p_ned.y() == 2.0);
  CHECK(batch.position[0].p_ned.z() == -10.0);
  CHECK(batch.position[0].v_ned.x() == 0.5);
  CHECK(batch.position[0].v_ned.y() == 0.0);
  CHECK(batch.position[0].v_ned.z() == -0.25);
  // Same time_boot_ms, arrived 1 ms later: the window minimum keeps it at kArrival.
  CHECK(batch.position[0].t_ns == kArrival);
  CHECK(decoder.counters().attitude == 1);
  CHECK(decoder.counters().position == 1);
  CHECK(decoder.counters().total_dropped() == 0);
}

TEST_CASE("mavlink decoder takes v1 and v2 frames alike") {
  Sender v1(1, 1, Protocol::kV1);
  Sender v2(1, 1, Protocol::kV2);
  NavDecoder decoder;
  NavBatch batch;
  for (Sender* sender : {&v1, &v2}) {
    REQUIRE(feed(decoder, attitude_frame(*sender, 1000, 0.3f, 0.2f, -2.0f), batch) == 1);
    CHECK(batch.attitude[0].q_ned_body.angularDistance(
              slant::quaternion_from_euler(0.3f, 0.2f, -2.0f)) < 1e-9);
    REQUIRE(feed(decoder, position_frame(*sender, 1000, 5.0f, -6.0f, -7.0f, 1.0f, 2.0f, 3.0f),
                 batch) == 1);
    CHECK(batch.position[0].p_ned == Eigen::Vector3d(5.0, -6.0, -7.0));
    CHECK(batch.position[0].v_ned == Eigen::Vector3d(1.0, 2.0, 3.0));
  }
  CHECK(decoder.counters().attitude == 2);
  CHECK(decoder.counters().position == 2);
  CHECK(decoder.counters().frames_ok == 4);
}

TEST_CASE("mavlink decoder takes ATTITUDE_QUATERNION and checks its norm") {
  Sender sender(1, 1);
  NavDecoder decoder;
  NavBatch batch;
  FrameBuffer buf{};
  const Eigen::Quaterniond q = slant::quaternion_from_euler(0.1, 0.05, 0.7);
  auto n = sender.encode_attitude_quaternion(
      buf.data(), buf.size(), 500,
      {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
       static_cast<float>(q.z())});
  REQUIRE(feed(decoder, frame(buf, n), batch) == 1);
  CHECK(batch.attitude[0].q_ned_body.angularDistance(q) < 1e-6);

  // 0.5 % off unit length: accepted and normalised.
  n = sender.encode_attitude_quaternion(buf.data(), buf.size(), 520, {1.005f, 0.0f, 0.0f, 0.0f});
  REQUIRE(feed(decoder, frame(buf, n), batch) == 1);
  CHECK(batch.attitude[0].q_ned_body.norm() == Approx(1.0).epsilon(1e-12));
  // 10 % off, or all zero: rejected.
  n = sender.encode_attitude_quaternion(buf.data(), buf.size(), 540, {1.1f, 0.0f, 0.0f, 0.0f});
  CHECK(feed(decoder, frame(buf, n), batch) == 0);
  n = sender.encode_attitude_quaternion(buf.data(), buf.size(), 560, {0.0f, 0.0f, 0.0f, 0.0f});
  CHECK(feed(decoder, frame(buf, n), batch) == 0);
  CHECK(decoder.counters().drops(NavDrop::kBadValue) == 2);
  CHECK(decoder.counters().attitude == 2);
}

TEST_CASE("mavlink decoder rejects NaN, inf and absurd values") {
  Sender sender(1, 1);
  NavDecoder decoder;
  NavBatch batch;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  CHECK(feed(decoder, attitude_frame(sender, 10, nan, 0.0f, 0.0f), batch) == 0);
  CHECK(feed(decoder, attitude_frame(sender, 10, 0.0f, inf, 0.0f), batch) == 0);
  CHECK(feed(decoder, attitude_frame(sender, 10, 3.2f, 0.0f, 0.0f), batch) == 0);   // > pi
  CHECK(feed(decoder, attitude_frame(sender, 10, 0.0f, -3.2f, 0.0f), batch) == 0);  // < -pi
  CHECK(feed(decoder, attitude_frame(sender, 10, 0.0f, 0.0f, 7.0f), batch) == 0);   // > 2 pi
  CHECK(feed(decoder, attitude_frame(sender, 10, 3.1f, -3.1f, 6.2f), batch) == 1);  // in range
  CHECK(feed(decoder, position_frame(sender, 10, nan, 0, 0, 0, 0, 0), batch) == 0);
  CHECK(feed(decoder, position_frame(sender, 10, 0, 0, 2e6f, 0, 0, 0), batch) == 0);
  CHECK(feed(decoder, position_frame(sender, 10, 0, 0, 0, 150, 150, 0), batch) == 0);  // 212 m/s
  CHECK(feed(decoder, position_frame(sender, 10, 0, 0, 0, 0, 0, -inf), batch) == 0);
  CHECK(feed(decoder, position_frame(sender, 10, 9e5f, -9e5f, 0, 140, 140, 0), batch) == 1);
  CHECK(decoder.counters().drops(NavDrop::kBadValue) == 9);
  CHECK(decoder.counters().total_dropped() == 9);
}

TEST_CASE("mavlink decoder drops and counts frames from other sources") {
  NavDecoderConfig config;
  config.sources = {{1, 1}, {7, 0}};  // autopilot 1/1, and any component of system 7
  NavDecoder decoder(config);
  NavBatch batch;
  Sender other_system(2, 1), other_component(1, 2), any_of_seven(7, 42);
  CHECK(feed(decoder, attitude_frame(other_system, 10, 0.1f, 0, 0), batch) == 0);
  CHECK(feed(decoder, attitude_frame(other_component, 10, 0.1f, 0, 0), batch) == 0);
  CHECK(feed(decoder, attitude_frame(any_of_seven, 10, 0.1f, 0, 0), batch) == 1);
  CHECK(decoder.counters().drops(NavDrop::kWrongSource) == 2);
  // HEARTBEAT (sys 1 comp 2) is from another component: wrong source; from
  // 7/2 it is a known message that is not navigation: ignored, not dropped.
  CHECK(feed(decoder, hex(kHeartbeatV2), batch) == 0);
  CHECK(decoder.counters().drops(NavDrop::kWrongSource) == 3);
  FrameBuffer buf{};
  Sender seven_hb(7, 2);
  auto n = seven_hb.encode_heartbeat(buf.data(), buf.size(), vector_heartbeat());
  CHECK(feed(decoder, frame(buf, n), batch) == 0);
  CHECK(decoder.counters().ignored == 1);
  CHECK(decoder.counters().total_dropped() == 3);

  SECTION("source address") {
    config.sources = {{1, 1}};
    config.source_address = "10.1.2.3:14550";
    NavDecoder by_address(config);
    Sender autopilot(1, 1);
    const auto bytes = attitude_frame(autopilot, 10, 0.1f, 0, 0);
    sockaddr_storage from{};
    bool port_given = false;
    REQUIRE(slant::mavlink::parse_udp_address("10.1.2.3:14550", from, port_given));
    const auto* sa = reinterpret_cast<const sockaddr*>(&from);
    CHECK(by_address.feed(bytes.data(), bytes.size(), kArrival, sa, sizeof(sockaddr_in), batch) ==
          1);
    REQUIRE(slant::mavlink::parse_udp_address("10.1.2.3:14551", from, port_given));
    CHECK(by_address.feed(bytes.data(), bytes.size(), kArrival, sa, sizeof(sockaddr_in), batch) ==
          0);
    REQUIRE(slant::mavlink::parse_udp_address("10.1.2.4:14550", from, port_given));
    CHECK(by_address.feed(bytes.data(), bytes.size(), kArrival, sa, sizeof(sockaddr_in), batch) ==
          0);
    // The same peer seen through a dual-stack IPv6 socket.
    REQUIRE(slant::mavlink::parse_udp_address("[::ffff:10.1.2.3]:14550", from, port_given));
    CHECK(by_address.feed(bytes.data(), bytes.size(), kArrival, sa, sizeof(sockaddr_in6), batch) ==
          1);
    CHECK(by_address.counters().drops(NavDrop::kWrongSource) == 2);
  }
  SECTION("bad configuration is refused at start-up") {
    config.source_address = "not-an-address";
    CHECK_THROWS_AS(NavDecoder(config), std::invalid_argument);
    config.source_address.clear();
    config.sources.clear();
    CHECK_THROWS_AS(NavDecoder(config), std::invalid_argument);
  }
}

TEST_CASE("mavlink decoder survives garbage and counts every reason") {
  NavDecoder decoder;
  NavBatch batch;
  const auto good = hex(kAttitude);

  SECTION("truncated at every length") {
    for (std::size_t cut = 1; cut < good.size(); ++cut) {
      std::vector<std::uint8_t> part(good.begin(), good.begin() + static_cast<long>(cut));
      CHECK(feed(decoder, part, batch) == 0);
    }
    CHECK(decoder.counters().drops(NavDrop::kTruncated) == good.size() - 1);
    CHECK(decoder.counters().total_dropped() == good.size() - 1);
    // A cut frame does not swallow the next datagram.
    CHECK(feed(decoder, good, batch) == 1);
  }
  SECTION("bad crc, in the crc and in the payload") {
    auto bad = good;
    bad.back() ^= 0x01;
    CHECK(feed(decoder, bad, batch) == 0);
    bad = good;
    bad[20] ^= 0x10;
    CHECK(feed(decoder, bad, batch) == 0);
    CHECK(decoder.counters().drops(NavDrop::kBadCrc) == 2);
  }
  SECTION("unknown message id, unknown incompat flag, empty and text datagrams") {
    // msgid 12345 is in no dialect slant knows.
    CHECK(feed(decoder, hex("fd 01 00 00 00 01 01 39 30 00 07 12 34"), batch) == 0);
    CHECK(decoder.counters().drops(NavDrop::kUnknownMessage) == 1);
    auto flagged = good;
    flagged[2] = 0x02;  // an incompat flag MAVLink 2 does not define
    CHECK(feed(decoder, flagged, batch) == 0);
    CHECK(feed(decoder, {}, batch) == 0);
    const std::string text = "hello, this is not mavlink";
    CHECK(feed(decoder, std::vector<std::uint8_t>(text.begin(), text.end()), batch) == 0);
    CHECK(decoder.counters().drops(NavDrop::kNotMavlink) == 3);
  }
  SECTION("frames after junk, and several frames in one datagram") {
    Sender sender(1, 1);
    std::vector<std::uint8_t> mixed = {'x', 0x00, 'y'};
    const auto a = attitude_frame(sender, 100, 0.1f, 0.2f, 0.3f);
    const auto p = position_frame(sender, 100, 1, 2, 3, 0, 0, 0);
    mixed.insert(mixed.end(), a.begin(), a.end());
    mixed.insert(mixed.end(), p.begin(), p.end());
    CHECK(feed(decoder, mixed, batch) == 2);
    CHECK(batch.attitude_count == 1);
    CHECK(batch.position_count == 1);
    // 17 attitudes in one datagram: 16 fit, one overflows.
    std::vector<std::uint8_t> many;
    for (int i = 0; i < 17; ++i) {
      const auto f = attitude_frame(sender, static_cast<std::uint32_t>(200 + i), 0.1f, 0, 0);
      many.insert(many.end(), f.begin(), f.end());
    }
    CHECK(feed(decoder, many, batch) == 16);
    CHECK(decoder.counters().drops(NavDrop::kOverflow) == 1);
  }
  SECTION("random datagrams") {
    std::mt19937 rng(1234);
    const int kDatagrams = 3000;
    for (int i = 0; i < kDatagrams; ++i) {
      std::vector<std::uint8_t> junk(rng() % 300);
      for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
      // Half of them start like a MAVLink frame, to get deep into the parser.
      if (!junk.empty() && i % 2 == 0) junk[0] = (i % 4 == 0) ? 0xfd : 0xfe;
      CHECK(feed(decoder, junk, batch) == 0);
    }
    const auto& c = decoder.counters();
    CHECK(c.datagrams == kDatagrams);
    CHECK(c.attitude + c.position == 0);
    // Every datagram is accounted for by at least one drop.
    CHECK(c.total_dropped() >= static_cast<std::uint64_t>(kDatagrams));
    // And the decoder still works.
    CHECK(feed(decoder, good, batch) == 1);
  }
}

TEST_CASE("mavlink clock mapper removes jitter and keeps a constant delay") {
  const std::int64_t host_boot_ns = 5'000'000'000;  // host time of the autopilot's boot
  const std::int64_t delay_ns = 3'000'000;           // constant link delay
  std::mt19937 rng(42);
  std::uniform_int_distribution<std::int64_t> jitter(0, 15'000'000);  // 0..15 ms queueing

  for (const std::int64_t latency_ns : {std::int64_t{0}, delay_ns}) {
    slant::mavlink::ClockMapperConfig config;
    config.latency_ns = latency_ns;
    BootClockMapper mapper(config);
    double worst_after_warmup_ns = 0.0;
    for (int k = 0; k < 3000; ++k) {  // 60 s at 50 Hz
      const std::uint32_t boot_ms = 1000 + 20 * static_cast<std::uint32_t>(k);
      const std::int64_t truth_ns = host_boot_ns + std::int64_t{boot_ms} * 1'000'000;
      const std::int64_t arrival_ns = truth_ns + delay_ns + jitter(rng);
      const std::int64_t t_ns = mapper.map(arrival_ns, boot_ms);
      CHECK(t_ns <= arrival_ns - latency_ns);  // never later than it arrived
      if (k >= 50) {  // after the first second
        const double error = static_cast<double>(t_ns - (truth_ns + delay_ns - latency_ns));
        worst_after_warmup_ns = std::max(worst_after_warmup_ns, std::abs(error));
      }
    }
    // Jitter of up to 15 ms is gone to well below a millisecond.
    CHECK(worst_after_warmup_ns < 500'000.0);
    CHECK(mapper.resets() == 0);
  }
}

TEST_CASE("mavlink clock mapper restarts on an autopilot reboot and follows its window") {
  BootClockMapper mapper;  // 10 s window
  // Boot 1: the autopilot booted at host 1 s; samples arrive with 2 ms delay.
  std::int64_t t = 0;
  for (std::uint32_t ms = 0; ms <= 60'000; ms += 100) {
    t = mapper.map(1'000'000'000 + std::int64_t{ms} * 1'000'000 + 2'000'000, ms);
  }
  CHECK(t == 1'000'000'000 + 60'000'000'000LL + 2'000'000);
  // Reboot: time_boot_ms restarts from 0, the autopilot booted at host 70 s.
  t = mapper.map(70'000'000'000 + 2'000'000, 0);
  CHECK(mapper.resets() == 1);
  CHECK(t == 70'000'000'000 + 2'000'000);
  // A small step back (an older sample) is not a reboot.
  mapper.map(70'500'000'000 + 2'000'000, 500);
  mapper.map(70'400'000'000 + 3'000'000, 400);
  CHECK(mapper.resets() == 1);
  // The offset grows by 5 ms (say, the clocks drift): adopted once the
  // smaller one has left the 10 s window, not before.
  const std::int64_t boot2 = 70'000'000'000;
  for (std::uint32_t ms = 1000; ms <= 30'000; ms += 100) {
    const std::int64_t arrival = boot2 + std::int64_t{ms} * 1'000'000 + 7'000'000;
    t = mapper.map(arrival, ms);
    if (ms == 5000) CHECK(t == arrival - 5'000'000);
  }
  CHECK(t == boot2 + 30'000'000'000LL + 7'000'000);
}

TEST_CASE("mavlink decoder stamps samples through the clock mapper") {
  NavDecoder decoder;
  NavBatch batch;
  Sender sender(1, 1);
  // Sample at boot 10.000 s arrives late (8 ms), the next one (boot 10.020 s)
  // on time (1 ms): the second sets the offset, and maps to boot + 1 ms.
  const std::int64_t host_boot = 2'000'000'000;
  feed(decoder, attitude_frame(sender, 10'000, 0, 0, 0), batch, host_boot + 10'008'000'000);
  CHECK(batch.attitude[0].t_ns == host_boot + 10'008'000'000);
  feed(decoder, position_frame(sender, 10'020, 0, 0, 0, 0, 0, 0), batch,
       host_boot + 10'021'000'000);
  CHECK(batch.position[0].t_ns == host_boot + 10'021'000'000);
  feed(decoder, attitude_frame(sender, 10'040, 0, 0, 0), batch, host_boot + 10'050'000'000);
  CHECK(batch.attitude[0].t_ns == host_boot + 10'041'000'000);
  // A reboot of the autopilot is counted.
  feed(decoder, attitude_frame(sender, 5, 0, 0, 0), batch, host_boot + 20'000'000'000);
  CHECK(decoder.counters().clock_resets == 1);
  CHECK(batch.attitude[0].t_ns == host_boot + 20'000'000'000);
}

TEST_CASE("mavlink signing: only frames signed with the key pass") {
  std::array<std::uint8_t, 32> key{};
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(i * 7 + 1);
  NavDecoderConfig config;
  config.signing_key = key;
  NavDecoder decoder(config);
  NavBatch batch;

  Sender signed_sender(1, 1);
  signed_sender.enable_signing(key, 0, slant::mavlink::signing_timestamp_now());
  const auto signed_frame = attitude_frame(signed_sender, 100, 0.1f, 0, 0);
  REQUIRE(signed_frame.size() == 10 + 8 + 2 + 13);  // payload trimmed to 8, signature 13
  CHECK((signed_frame[2] & 0x01) == 0x01);
  CHECK(feed(decoder, signed_frame, batch) == 1);
  // The next frame of the stream has a later timestamp: fine.
  CHECK(feed(decoder, attitude_frame(signed_sender, 120, 0.1f, 0, 0), batch) == 1);
  // A replay of the first frame is refused.
  CHECK(feed(decoder, signed_frame, batch) == 0);
  // Unsigned, v1, and signed with another key.
  Sender plain(1, 1);
  CHECK(feed(decoder, attitude_frame(plain, 140, 0.1f, 0, 0), batch) == 0);
  Sender v1(1, 1, Protocol::kV1);
  CHECK(feed(decoder, attitude_frame(v1, 160, 0.1f, 0, 0), batch) == 0);
  auto wrong_key = key;
  wrong_key[0] ^= 0xff;
  Sender impostor(1, 1);
  impostor.enable_signing(wrong_key, 0, slant::mavlink::signing_timestamp_now() + 1000);
  CHECK(feed(decoder, attitude_frame(impostor, 180, 0.1f, 0, 0), batch) == 0);
  CHECK(decoder.counters().drops(NavDrop::kSignature) == 4);
  CHECK(decoder.counters().attitude == 2);

  // Without a key configured, signed frames are taken as they are.
  NavDecoder open_decoder;
  CHECK(feed(open_decoder, attitude_frame(signed_sender, 200, 0.1f, 0, 0), batch) == 1);
}

TEST_CASE("mavlink output messages decode back with the generated code") {
  Sender sender(42, 191);
  FrameBuffer buf{};
  SECTION("SLANT_GATE") {
    slant::mavlink::Gate gate;
    gate.time_usec = 123'456'789'012ULL;
    gate.id = 3;
    gate.state = slant::mavlink::GateState::kConfirmed;
    gate.left_ned = {10.0f, -3.0f, 0.0f};
    gate.right_ned = {10.0f, 3.0f, 0.0f};
    gate.center_ned = {10.0f, 0.0f, -3.0f};
    gate.normal_ne = {1.0f, 0.0f};
    gate.width_m = 6.0f;
    gate.hits = 57;
    gate.confidence = 0.9f;
    gate.waypoint_ned = {10.0f, 0.0f, -3.0f};
    gate.approach_yaw_rad = 0.25f;
    const auto n = sender.encode_gate(buf.data(), buf.size(), gate);
    const auto msg = parse_one(buf, n);
    CHECK(msg.msgid == 41001);
    CHECK(msg.sysid == 42);
    CHECK(msg.compid == 191);
    mavlink_slant_gate_t g;
    mavlink_msg_slant_gate_decode(&msg, &g);
    CHECK(g.time_usec == gate.time_usec);
    CHECK(g.id == 3);
    CHECK(g.state == SLANT_GATE_STATE_CONFIRMED);
    CHECK(g.left_e == -3.0f);
    CHECK(g.right_e == 3.0f);
    CHECK(g.center_d == -3.0f);
    CHECK(g.normal_n == 1.0f);
    CHECK(g.width == 6.0f);
    CHECK(g.hits == 57);
    CHECK(g.confidence == 0.9f);
    CHECK(g.waypoint_d == -3.0f);
    CHECK(g.approach_yaw == 0.25f);
  }
  SECTION("SLANT_OBSTACLE_BOX") {
    slant::mavlink::ObstacleBox box;
    box.time_usec = 99;
    box.id = 17;
    box.count = 4;
    box.min_ned = {1.0f, 2.0f, -6.0f};
    box.max_ned = {1.5f, 2.5f, -0.2f};
    box.centroid_ned = {1.2f, 2.2f, -3.0f};
    box.hits = 321;
    box.flags = slant::mavlink::kBoxNew | slant::mavlink::kBoxGatePillar;
    const auto n = sender.encode_obstacle_box(buf.data(), buf.size(), box);
    const auto msg = parse_one(buf, n);
    mavlink_slant_obstacle_box_t b;
    mavlink_msg_slant_obstacle_box_decode(&msg, &b);
    CHECK(b.id == 17);
    CHECK(b.count == 4);
    CHECK(b.min_d == -6.0f);
    CHECK(b.max_d == -0.2f);
    CHECK(b.centroid_n == 1.2f);
    CHECK(b.hits == 321);
    CHECK(b.flags == (SLANT_BOX_FLAGS_NEW | SLANT_BOX_FLAGS_GATE_PILLAR));
  }
  SECTION("SLANT_HEALTH") {
    slant::mavlink::Health health;
    health.cycle_time_last_us = 1800;
    health.cycle_time_worst_us = 9000;
    health.deadline_misses = 2;
    health.scans_processed = 4000;
    health.scans_dropped = 3;
    health.nav_age_ms = 12;
    health.boxes = 9;
    health.scanner_state = slant::mavlink::ScannerState::kStreaming;
    health.flags = slant::mavlink::kHealthHeightValid | slant::mavlink::kHealthNavOk;
    health.height_m = 3.25f;
    const auto n = sender.encode_health(buf.data(), buf.size(), health);
    const auto msg = parse_one(buf, n);
    mavlink_slant_health_t h;
    mavlink_msg_slant_health_decode(&msg, &h);
    CHECK(h.cycle_time_worst == 9000);
    CHECK(h.deadline_misses == 2);
    CHECK(h.scans_processed == 4000);
    CHECK(h.nav_age == 12);
    CHECK(h.scanner_state == SLANT_SCANNER_STATE_STREAMING);
    CHECK(h.flags == 3);
    CHECK(h.height == 3.25f);
  }
  SECTION("OBSTACLE_DISTANCE and STATUSTEXT") {
    slant::mavlink::ObstacleDistance od;
    od.time_usec = 5;
    od.distances_cm.fill(slant::mavlink::ObstacleDistance::kUnknown);
    od.distances_cm[36] = 850;
    od.increment_deg = 5;
    od.min_distance_cm = 10;
    od.max_distance_cm = 3000;
    od.angle_offset_deg = -90.0f;
    auto n = sender.encode_obstacle_distance(buf.data(), buf.size(), od);
    auto msg = parse_one(buf, n);
    mavlink_obstacle_distance_t o;
    mavlink_msg_obstacle_distance_decode(&msg, &o);
    CHECK(o.distances[36] == 850);
    CHECK(o.distances[0] == 65535);
    CHECK(o.increment == 5);
    CHECK(o.angle_offset == -90.0f);
    CHECK(o.frame == MAV_FRAME_BODY_FRD);

    const std::string long_text(60, 'a');
    n = sender.encode_statustext(buf.data(), buf.size(), slant::mavlink::kMavSeverityInfo,
                                 "slant: gate confirmed " + long_text);
    msg = parse_one(buf, n);
    mavlink_statustext_t st;
    mavlink_msg_statustext_decode(&msg, &st);
    CHECK(st.severity == MAV_SEVERITY_INFO);
    CHECK(std::string(st.text, 50) == ("slant: gate confirmed " + long_text).substr(0, 50));
  }
}

TEST_CASE("mavlink udp addresses parse numerically") {
  sockaddr_storage a{};
  bool port = false;
  CHECK(slant::mavlink::parse_udp_address("127.0.0.1:14540", a, port));
  CHECK(port);
  CHECK(a.ss_family == AF_INET);
  CHECK(ntohs(reinterpret_cast<sockaddr_in&>(a).sin_port) == 14540);
  CHECK(slant::mavlink::parse_udp_address("192.168.0.7", a, port));
  CHECK_FALSE(port);
  CHECK(slant::mavlink::parse_udp_address("[::1]:9", a, port));
  CHECK(a.ss_family == AF_INET6);
  CHECK(port);
  CHECK(slant::mavlink::parse_udp_address("fe80::1", a, port));
  CHECK_FALSE(port);
  CHECK_FALSE(slant::mavlink::parse_udp_address("localhost:14540", a, port));
  CHECK_FALSE(slant::mavlink::parse_udp_address("1.2.3.4:", a, port));
  CHECK_FALSE(slant::mavlink::parse_udp_address("1.2.3.4:70000", a, port));
  CHECK_FALSE(slant::mavlink::parse_udp_address("[::1", a, port));
}

TEST_CASE("mavlink navigation over a real loopback UDP socket") {
  slant::mavlink::UdpSocket rx;
  REQUIRE(rx.bind("127.0.0.1:0") == "");
  const auto port = rx.local_port();
  REQUIRE(port != 0);
  slant::mavlink::UdpSocket tx;
  REQUIRE(tx.bind("127.0.0.1:0") == "");
  sockaddr_storage to{};
  bool given = false;
  REQUIRE(slant::mavlink::parse_udp_address("127.0.0.1:" + std::to_string(port), to, given));

  NavDecoderConfig config;
  config.source_address = "127.0.0.1:" + std::to_string(tx.local_port());
  NavDecoder decoder(config);
  NavDecoderConfig elsewhere_config;
  elsewhere_config.source_address = "127.0.0.1:1";  // another port
  NavDecoder elsewhere(elsewhere_config);

  Sender sender(1, 1);
  const auto bytes = attitude_frame(sender, 1234, 0.2f, -0.1f, 0.4f);
  const std::int64_t before = slant::mavlink::monotonic_now_ns();
  REQUIRE(tx.send_to(bytes.data(), bytes.size(), to));
  REQUIRE(rx.wait_readable(5000));
  std::array<std::uint8_t, 2048> buffer{};
  slant::mavlink::Datagram datagram;
  REQUIRE(rx.receive(buffer.data(), buffer.size(), datagram));
  CHECK(datagram.size == bytes.size());
  CHECK_FALSE(datagram.truncated);
  CHECK(datagram.arrival_ns >= before);
  CHECK(datagram.arrival_ns - before < 5'000'000'000);

  NavBatch batch;
  const auto* from = reinterpret_cast<const sockaddr*>(&datagram.from);
  CHECK(decoder.feed(buffer.data(), datagram.size, datagram.arrival_ns, from, datagram.from_len,
                     batch) == 1);
  CHECK(batch.attitude[0].t_ns == datagram.arrival_ns);
  CHECK(batch.attitude[0].q_ned_body.angularDistance(
            slant::quaternion_from_euler(0.2f, -0.1f, 0.4f)) < 1e-9);
  CHECK(elsewhere.feed(buffer.data(), datagram.size, datagram.arrival_ns, from,
                       datagram.from_len, batch) == 0);
  CHECK(elsewhere.counters().drops(NavDrop::kWrongSource) == 1);
  // Nothing more waiting: receive says so without blocking.
  CHECK_FALSE(rx.receive(buffer.data(), buffer.size(), datagram));
  CHECK(rx.error() == 0);
}

TEST_CASE("mavlink encoding and decoding allocate nothing") {
  NavDecoderConfig config;
  config.signing_key = std::array<std::uint8_t, 32>{1, 2, 3};
  NavDecoder decoder(config);
  Sender sender(1, 1);
  sender.enable_signing(*config.signing_key, 0, 1000);
  NavBatch batch;
  FrameBuffer buf{};
  std::array<std::uint8_t, 64> junk{};
  std::mt19937 rng(5);
  for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
  const std::size_t before = g_allocations.load();
  int samples = 0;
  for (std::uint32_t i = 0; i < 500; ++i) {
    std::size_t n = sender.encode_attitude(buf, 1000 + 20 * i, 0.1f, 0.2f, 0.3f);
    samples += decoder.feed(buf.data(), n, kArrival + 20'000'000LL * i, batch);
    n = sender.encode_local_position_ned(buf, 1000 + 20 * i, 1, 2, 3, 0, 0, 0);
    samples += decoder.feed(buf.data(), n, kArrival + 20'000'000LL * i, batch);
    samples += decoder.feed(junk.data(), junk.size(), kArrival, batch);
    slant::mavlink::Gate gate;
    n = sender.encode_gate(buf.data(), buf.size(), gate);
    samples += decoder.feed(buf.data(), n, kArrival, batch);  // not navigation: ignored
  }
  const std::size_t allocations = g_allocations.load() - before;
  CHECK(samples == 1000);
  CHECK(allocations == 0);
}
