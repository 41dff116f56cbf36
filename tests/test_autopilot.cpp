// The autopilot link's own protocol logic (src/mavlink/autopilot.cpp): TIMESYNC's
// offset/drift fit and the stream requests, on host times given by the test.
#include <catch2/catch.hpp>

#include <cstdint>
#include <random>

#include "slant/mavlink/autopilot.hpp"
#include "slant/mavlink/messages.hpp"

using slant::mavlink::StreamRequester;
using slant::mavlink::TimeSync;

namespace {
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kS = 1'000'000'000;
}  // namespace

TEST_CASE("timesync: offset, drift and spread from round trips of varying length") {
  TimeSync ts;
  const std::int64_t boot_host = 5'000 * kS;  // the autopilot booted at this host time
  const double drift = 150e-6;                // and its clock runs 150 ppm fast
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> queue_us(0, 1000);  // extra delay, one way or the other
  std::int64_t now = boot_host + 60 * kS;
  for (int i = 0; i < 80; ++i) {
    REQUIRE(ts.request_due(now));
    const std::int64_t ts1 = ts.make_request(now);
    const std::int64_t out_ns = 200'000 + queue_us(rng) * 1000;  // 0.2 ms + queueing
    const std::int64_t back_ns = 200'000 + (i % 3 == 0 ? queue_us(rng) * 1000 : 0);
    const std::int64_t at_autopilot = now + out_ns;
    const auto tc1 = static_cast<std::int64_t>(static_cast<double>(at_autopilot - boot_host) * (1.0 + drift));
    now = at_autopilot + back_ns;
    REQUIRE(ts.on_answer(tc1, ts1, now));
    now += (ts.answers() < 8 ? 100 : 1000) * kMs;  // fast until 8 answers, then 1 Hz
  }
  REQUIRE(ts.has_offset());
  // The true offset at `now`: host − autopilot clock.
  const double autopilot_now = static_cast<double>(now - boot_host) * (1.0 + drift);
  const double truth = static_cast<double>(now) - autopilot_now;
  CHECK(std::abs(static_cast<double>(ts.offset_at(now)) - truth) < 0.5 * kMs);
  CHECK(ts.drift_ppm() == Approx(-150.0).margin(10.0));
  CHECK(ts.rtt_min_ns() >= 400'000);
  CHECK(ts.rtt_min_ns() < 600'000);
  CHECK(ts.rtt_ns() >= ts.rtt_min_ns());
  CHECK(ts.spread_ns() < kMs);
  CHECK(ts.answers() == 80);
}

TEST_CASE("timesync: drift seen within seconds of a boot, though the first answers were the quickest") {
  // After a boot the first answers come 100 ms apart, and on a machine that
  // then gets loaded they are also the quickest: a quicker half of the whole
  // window would be those alone, a fraction of a second with no drift in it.
  TimeSync ts;
  const std::int64_t boot_host = 700 * kS;
  const double drift = 200e-6;
  std::int64_t now = boot_host + 1 * kS;
  for (int i = 0; i < 16; ++i) {
    const std::int64_t ts1 = ts.make_request(now);
    const std::int64_t one_way = (i < 8 ? 150 : 900 + 37 * (i % 5)) * 1000;  // loaded later
    const auto tc1 = static_cast<std::int64_t>(static_cast<double>(now + one_way - boot_host) * (1.0 + drift));
    now += 2 * one_way;
    REQUIRE(ts.on_answer(tc1, ts1, now));
    now += (i < 8 ? 100 : 1000) * kMs;
  }
  CHECK(ts.drift_ppm() == Approx(-200.0).margin(20.0));
  const double truth = static_cast<double>(now) - static_cast<double>(now - boot_host) * (1.0 + drift);
  CHECK(std::abs(static_cast<double>(ts.offset_at(now)) - truth) < 0.2 * kMs);
}

TEST_CASE("timesync: answers to nobody's request are refused, a clock running back restarts") {
  TimeSync ts;
  std::int64_t now = 100 * kS;
  CHECK_FALSE(ts.on_answer(5 * kS, 12345, now));  // we never asked with ts1 12345
  const std::int64_t a = ts.make_request(now);
  CHECK(ts.on_answer(50 * kS, a, now + kMs));
  CHECK_FALSE(ts.on_answer(50 * kS, a, now + 2 * kMs));  // answered already
  const std::int64_t b = ts.make_request(now + kS);
  CHECK(ts.on_answer(1 * kS, b, now + kS + kMs));  // the autopilot's clock went back: a reboot
  CHECK(ts.resets() == 1);
  // The offset is now the new boot's: host now − 1 s of autopilot time.
  CHECK(std::abs(ts.offset_at(now + kS + kMs) - (now + kS + kMs / 2 - 1 * kS)) < kMs);
}

TEST_CASE("stream requests: asked until arriving, again after a stop and a reboot") {
  StreamRequester sr(50.0, 1, 1);
  StreamRequester::Request r;
  std::int64_t t = 10 * kS;
  REQUIRE(sr.next_request(t, r));
  CHECK(r.msgid == slant::mavlink::kMsgIdAttitudeQuaternion);
  CHECK(r.interval_us == 20000.0f);
  CHECK_FALSE(sr.next_request(t + 50 * kMs, r));  // one at a time, 100 ms apart
  REQUIRE(sr.next_request(t + 100 * kMs, r));
  CHECK(r.msgid == slant::mavlink::kMsgIdLocalPositionNed);
  CHECK_FALSE(sr.next_request(t + 500 * kMs, r));  // not yet a second
  // Only the attitude arrives; the position is asked again a second later.
  for (int i = 0; i < 60; ++i) sr.on_message(31, 1000u + static_cast<std::uint32_t>(i) * 20u, t + 600 * kMs + i * 20 * kMs);
  REQUIRE(sr.next_request(t + 1100 * kMs, r));
  CHECK(r.msgid == slant::mavlink::kMsgIdLocalPositionNed);
  CHECK(sr.stream(1).requests == 2);
  // Both arriving: nothing to ask.
  t += 2 * kS;
  sr.on_message(31, 3000, t);
  sr.on_message(32, 3000, t);
  CHECK(sr.streaming(t));
  CHECK_FALSE(sr.next_request(t + 500 * kMs, r));
  // A reboot: time_boot_ms back to 200 ms; both are asked for again.
  sr.on_message(32, 200, t + 600 * kMs);
  CHECK(sr.reboots() == 1);
  REQUIRE(sr.next_request(t + 700 * kMs, r));
  CHECK(r.msgid == slant::mavlink::kMsgIdAttitudeQuaternion);
}

TEST_CASE("stream requests: a refused quaternion falls back to ATTITUDE, heartbeat silence is a reboot") {
  StreamRequester sr(25.0, 1, 1);
  StreamRequester::Request r;
  const std::int64_t t = 5 * kS;
  REQUIRE(sr.next_request(t, r));
  CHECK(r.interval_us == 40000.0f);
  sr.on_command_ack(slant::mavlink::kMavCmdSetMessageInterval, 3 /* UNSUPPORTED */, t + kMs);
  REQUIRE(sr.next_request(t + 100 * kMs, r));
  CHECK(r.msgid == slant::mavlink::kMsgIdAttitude);
  sr.on_heartbeat(t);
  sr.on_heartbeat(t + kS);
  CHECK(sr.reboots() == 0);
  sr.on_heartbeat(t + 5 * kS);
  CHECK(sr.reboots() == 1);
  sr.link_restarted();  // our own outage: the next heartbeat after silence is no reboot
  sr.on_heartbeat(t + 10 * kS);
  CHECK(sr.reboots() == 1);
}
