// Sensor clock: 24-bit unwrapping, TM1 offset, drift tracking over 10 minutes of
// simulated time at +-100 ppm (run much faster than real time).
#include <cmath>
#include <cstdint>
#include <random>

#include <catch2/catch.hpp>

#include "slant/hokuyo/clock.hpp"

using namespace slant::hokuyo;

TEST_CASE("clock: 24-bit sensor time unwraps across the wrap and allows small steps back") {
  SensorTimeUnwrapper u;
  CHECK(u.unwrap(0xFFFFF0) == 0xFFFFF0);
  CHECK(u.unwrap(0xFFFFFF) == 0xFFFFFF);
  CHECK(u.unwrap(0x000005) == 0x1000005);
  CHECK(u.unwrap(0x000003) == 0x1000003);  // 2 ms back: not a wrap
  CHECK(u.unwrap(0x7FFFFF) == 0x17FFFFF);
  CHECK(u.unwrap(0xFFFFFE) == 0x1FFFFFE);
  CHECK(u.unwrap(0x000001) == 0x2000001);
  u.reset();
  CHECK(u.unwrap(42) == 42);
}

TEST_CASE("clock: TM1 median offset ignores long round trips") {
  ClockSync s;
  // Truth: host = sensor_ms * 1e6 + 7'000'000'000 (+ the reading's sub-ms phase).
  const std::int64_t offset = 7'000'000'000;
  // Readings at sensor 1000.3 ms, 1010.8 ms, ... with 0.4 ms round trips.
  const double phases[] = {0.3, 0.8, 0.1, 0.6, 0.45, 0.9, 0.05};
  for (int i = 0; i < 7; ++i) {
    const double sensor_cont_ms = 1000.0 + 10.0 * i + phases[i];
    const auto read_host = static_cast<std::int64_t>(sensor_cont_ms * 1e6) + offset;
    s.add(read_host - 200'000, read_host + 200'000, 1000 + 10 * i);
  }
  // Two round trips of 30 ms with the reading late: would pull the offset.
  s.add(offset + 2'000'000'000 - 1'000'000, offset + 2'000'000'000 + 29'000'000, 2000);
  s.add(offset + 2'100'000'000 - 1'000'000, offset + 2'100'000'000 + 29'000'000, 2100);
  std::int64_t est = 0;
  int used = 0;
  std::int64_t shortest = 0;
  REQUIRE(s.offset_ns(5'000'000, est, &used, &shortest));
  CHECK(used == 7);
  CHECK(shortest == 400'000);
  // Median of phase errors (phase - 0.5): 0.45 -> -0.05 ms.
  CHECK(std::llabs(est - offset) <= 60'000);
  ClockSync none;
  none.add(0, 30'000'000, 5);
  CHECK_FALSE(none.offset_ns(5'000'000, est));
}

namespace {

// The sensor's clock runs (1 + ppm) fast; one turn is exactly 25 sensor ms.
struct Flight {
  double ppm;
  std::int64_t host_zero_ns = 987'654'321'000'000;  // host monotonic when sensor reads s0
  double s0_ms = 16'777'216.0 - 300'000.0;           // wraps 5 minutes in
  double sensor_cont_ms(std::int64_t host_ns) const {
    return s0_ms + static_cast<double>(host_ns - host_zero_ns) * 1e-6 * (1.0 + ppm * 1e-6);
  }
  std::int64_t host_at_sensor(double sensor_ms) const {
    return host_zero_ns + std::llround((sensor_ms - s0_ms) * 1e6 / (1.0 + ppm * 1e-6));
  }
  static std::uint32_t raw(double sensor_ms) {
    return static_cast<std::uint32_t>(static_cast<std::int64_t>(std::floor(sensor_ms))) & 0xFFFFFF;
  }
};

struct Result {
  double max_error_ms = 0.0;
  double drift_ppm = 0.0;
  long scans = 0;
};

Result fly(double ppm, bool with_sync, std::uint32_t seed) {
  Flight f{ppm};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  SensorTimeUnwrapper unwrap;
  ClockSync sync;
  // TM1 round trips at start: 0.2-1.5 ms, the reading somewhere in the middle
  // third; every fourth one delayed by a busy host (8-30 ms).
  std::int64_t t = f.host_zero_ns + 50'000'000;
  std::int64_t last_tm_ms = 0;
  for (int i = 0; i < 12; ++i) {
    const auto rtt = static_cast<std::int64_t>((0.2 + 1.3 * u01(rng)) * 1e6) +
                     (i % 4 == 3 ? static_cast<std::int64_t>((8 + 22 * u01(rng)) * 1e6) : 0);
    const auto read_at = t + static_cast<std::int64_t>(static_cast<double>(rtt) * (0.4 + 0.2 * u01(rng)));
    last_tm_ms = unwrap.unwrap(Flight::raw(f.sensor_cont_ms(read_at)));
    sync.add(t, t + rtt, last_tm_ms);
    t += rtt + static_cast<std::int64_t>(3e6 * u01(rng));
  }
  std::int64_t offset = 0;
  REQUIRE(sync.offset_ns(5'000'000, offset));
  ScanClock clock;
  const std::int64_t sweep_ns = 1081LL * 17361;
  clock.start(with_sync, offset, last_tm_ms, sweep_ns + 1'000'000);

  // Streaming starts 0.3 s later; 10 minutes of scans.
  const double first_scan_sensor_ms = f.sensor_cont_ms(t + 300'000'000) + 0.37;
  Result res;
  std::int64_t stall_until = 0;
  for (long i = 0; i < 24'000; ++i) {
    const double s_ms = first_scan_sensor_ms + 25.0 * static_cast<double>(i);
    const std::int64_t truth_step0 = f.host_at_sensor(s_ms);
    // Arrival: sweep + transfer (1 ms) + jitter: 20-400 us mostly, 5 % late by
    // 2-25 ms, and one 3 s stall during which scans arrive in a late burst.
    std::int64_t arrival = truth_step0 + sweep_ns + 1'000'000 +
                           static_cast<std::int64_t>((0.02 + 0.38 * u01(rng)) * 1e6);
    if (u01(rng) < 0.05) arrival += static_cast<std::int64_t>((2 + 23 * u01(rng)) * 1e6);
    if (i == 9000) stall_until = arrival + 3'000'000'000;
    if (arrival < stall_until) arrival = stall_until + 1'000'000;
    const std::int64_t sensor_ms = unwrap.unwrap(Flight::raw(s_ms));
    clock.add_scan(sensor_ms, arrival);
    const double err_ms = static_cast<double>(clock.event_time_ns(sensor_ms) - truth_step0) * 1e-6;
    res.max_error_ms = std::max(res.max_error_ms, std::fabs(err_ms));
    ++res.scans;
  }
  res.drift_ppm = clock.drift_ppm();
  return res;
}

}  // namespace

TEST_CASE("clock: scan times within 1 ms of truth over 10 minutes at +100 ppm") {
  const Result r = fly(100.0, true, 1);
  INFO("max error " << r.max_error_ms << " ms, drift estimate " << r.drift_ppm << " ppm");
  CHECK(r.scans == 24'000);
  CHECK(r.max_error_ms < 1.0);
  CHECK(r.drift_ppm == Approx(100.0).margin(5.0));
}

TEST_CASE("clock: scan times within 1 ms of truth over 10 minutes at -100 ppm") {
  const Result r = fly(-100.0, true, 2);
  INFO("max error " << r.max_error_ms << " ms, drift estimate " << r.drift_ppm << " ppm");
  CHECK(r.max_error_ms < 1.0);
  CHECK(r.drift_ppm == Approx(-100.0).margin(5.0));
}

TEST_CASE("clock: no drift, many seeds") {
  for (std::uint32_t seed = 10; seed < 15; ++seed) {
    const Result r = fly(0.0, true, seed);
    INFO("seed " << seed << " max error " << r.max_error_ms << " ms");
    CHECK(r.max_error_ms < 1.0);
    CHECK(std::fabs(r.drift_ppm) < 5.0);
  }
}

TEST_CASE("clock: without TM1 sync the drift is still tracked") {
  const Result r = fly(80.0, false, 3);
  INFO("max error " << r.max_error_ms << " ms, drift " << r.drift_ppm << " ppm");
  CHECK(r.drift_ppm == Approx(80.0).margin(5.0));
  // Offset then rests on the assumed latency: here the truth matches it, so the
  // error is the jitter floor plus the counter's phase.
  CHECK(r.max_error_ms < 1.5);
}
