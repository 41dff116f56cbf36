// slantd's parts: the fixed-rate schedule and its timer, the queues between
// its threads, the recorder, and the MAVLink outputs made from the pipeline.
// (End-to-end runs against the emulator with pymavlink: tests/slantd_peer.py.)
#include <poll.h>
#include <time.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "outputs.hpp"
#include "recorder.hpp"
#include "schedule.hpp"
#include "slant/geometry.hpp"
#include "slant/slog/reader.hpp"
#include "spsc.hpp"

using namespace slant;
using namespace slant::daemon;

namespace {

constexpr std::int64_t kMs = 1'000'000;

void sleep_ns(std::int64_t ns) {
  const timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  ::nanosleep(&ts, nullptr);
}

// Waits on the timer the way the daemon's loop does.
std::int64_t wait_for(CycleTimer& timer, std::int64_t deadline) {
  timer.acknowledge();
  REQUIRE(timer.arm(deadline));
  std::int64_t now = monotonic_now_ns();
  while (now < deadline) {
    pollfd p{timer.fd(), POLLIN, 0};
    const timespec guard{1, 0};
    ::ppoll(&p, 1, &guard, nullptr);
    if (p.revents & POLLIN) timer.acknowledge();
    now = monotonic_now_ns();
  }
  return now;
}

// A box of obstacle points filling [lo, hi] (NED) on a 5 cm grid.
void add_box(BoxMerger& boxes, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  for (double n = lo.x(); n <= hi.x() + 1e-9; n += 0.05) {
    for (double e = lo.y(); e <= hi.y() + 1e-9; e += 0.05) {
      for (double d = lo.z(); d <= hi.z() + 1e-9; d += 0.05) boxes.add_point({n, e, d});
    }
  }
}

Pose pose_at(double n, double e, double d, double yaw_deg) {
  Pose p;
  p.p_ned = Eigen::Vector3d(n, e, d);
  p.q_ned_body = quaternion_from_euler(0.0, 0.0, yaw_deg * kDegToRad);
  return p;
}

}  // namespace

TEST_CASE("schedule: a cycle that ends in time keeps the grid") {
  FixedRateSchedule s(25 * kMs);
  s.start(1000 * kMs);
  CHECK(s.deadline_ns() == 1000 * kMs);
  CHECK(s.finish_cycle(1010 * kMs) == 0);
  CHECK(s.deadline_ns() == 1025 * kMs);
  // Ending exactly on the next deadline is still in time.
  CHECK(s.finish_cycle(1050 * kMs) == 0);
  CHECK(s.deadline_ns() == 1050 * kMs);
  CHECK(s.missed_deadlines() == 0);
  CHECK(s.cycles() == 2);
}

TEST_CASE("schedule: an overrun skips ahead on the grid and counts the skipped deadlines") {
  FixedRateSchedule s(25 * kMs);
  s.start(0);
  CHECK(s.finish_cycle(5 * kMs) == 0);     // cycle due at 0
  CHECK(s.finish_cycle(60 * kMs) == 1);    // due at 25, ran to 60: 50 is gone
  CHECK(s.deadline_ns() == 75 * kMs);      // not 50 (no bunching), not 85 (off the grid)
  CHECK(s.finish_cycle(76 * kMs) == 0);
  CHECK(s.deadline_ns() == 100 * kMs);
  CHECK(s.finish_cycle(251 * kMs) == 6);   // 125, 150, ... 250 gone
  CHECK(s.deadline_ns() == 275 * kMs);
  CHECK(s.missed_deadlines() == 7);
  CHECK(s.late_cycles() == 2);
  CHECK(s.cycles() == 4);
}

TEST_CASE("duration stats: quantiles to the microsecond, exact maximum") {
  DurationStats d;
  CHECK(d.quantile_ns(0.5) == 0);
  for (int us = 1; us <= 100; ++us) d.add(us * 1000);
  CHECK(d.count() == 100);
  CHECK(d.quantile_ns(0.5) >= 50'000);
  CHECK(d.quantile_ns(0.5) <= 51'000);
  CHECK(d.quantile_ns(0.99) >= 99'000);
  CHECK(d.quantile_ns(0.99) <= 100'000);
  CHECK(d.max_ns() == 100'000);
  CHECK(d.last_ns() == 100'000);
  CHECK(d.mean_ns() == Approx(50'500.0));
  CHECK(d.quantile_ns(0.0) == 2'000);  // the first sample, 1 us, is in the bin [1, 2) us
  // Beyond 20 ms, millisecond bins; the quantile never exceeds the maximum.
  for (int k = 0; k < 100; ++k) d.add(35'400'000);
  CHECK(d.quantile_ns(0.9) == 35'400'000);
  CHECK(d.max_ns() == 35'400'000);
  d.add(80'200'000);
  CHECK(d.quantile_ns(0.99) == 36'000'000);  // the upper edge of the 35..36 ms bin
  CHECK(d.quantile_ns(1.0) == 80'200'000);
  d.add(5'000'000'000);  // past the last bin: counted, and the maximum is exact
  CHECK(d.count() == 202);
  CHECK(d.quantile_ns(1.0) == 5'000'000'000);
}

TEST_CASE("cycle timer: wakes at the absolute deadline, not before") {
  CycleTimer timer;
  const std::int64_t deadline = monotonic_now_ns() + 30 * kMs;
  const std::int64_t woke = wait_for(timer, deadline);
  CHECK(woke >= deadline);
  CHECK(woke - deadline < 200 * kMs);  // generous: a loaded 2-core machine
}

TEST_CASE("cycle timer + schedule: a real overrun is skipped, the next cycles are on the grid") {
  constexpr std::int64_t kPeriod = 10 * kMs;
  CycleTimer timer;
  FixedRateSchedule s(kPeriod);
  const std::int64_t t0 = monotonic_now_ns() + kPeriod;
  s.start(t0);
  std::vector<std::int64_t> starts;
  std::int64_t missed_at_5 = -1;
  for (int k = 0; k < 12; ++k) {
    const std::int64_t deadline = s.deadline_ns();
    const std::int64_t woke = wait_for(timer, deadline);
    CHECK(woke >= deadline);
    starts.push_back(woke);
    if (k == 5) sleep_ns(35 * kMs);  // one cycle takes 3.5 periods
    const std::int64_t end = monotonic_now_ns();
    const std::int64_t missed = s.finish_cycle(end);
    if (k == 5) missed_at_5 = missed;
    CHECK((s.deadline_ns() - t0) % kPeriod == 0);  // always on the grid
    CHECK(s.deadline_ns() > end);                  // and in the future: no catching up
  }
  CHECK(missed_at_5 >= 3);
  CHECK(s.missed_deadlines() >= 3);
  // The cycle after the overrun did not start before the overrun ended.
  CHECK(starts[6] - starts[5] >= 35 * kMs);
}

TEST_CASE("spsc ring: fixed capacity, refuses when full, first in first out") {
  SpscRing<int> ring(4);
  CHECK(ring.capacity() == 4);
  CHECK(ring.front() == nullptr);
  for (int i = 0; i < 4; ++i) CHECK(ring.push(i));
  CHECK_FALSE(ring.push(99));
  CHECK(ring.size() == 4);
  for (int i = 0; i < 4; ++i) {
    REQUIRE(ring.front() != nullptr);
    CHECK(*ring.front() == i);
    ring.pop();
  }
  CHECK(ring.front() == nullptr);
}

TEST_CASE("spsc ring: 200000 items between two threads arrive whole and in order") {
  SpscRing<std::uint64_t> ring(64);
  constexpr std::uint64_t kItems = 200000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems;) {
      if (ring.push(i * 2654435761u)) ++i;
    }
  });
  std::uint64_t expected = 0;
  bool in_order = true;
  while (expected < kItems) {
    if (const std::uint64_t* v = ring.front()) {
      in_order = in_order && *v == expected * 2654435761u;
      ring.pop();
      ++expected;
    }
  }
  producer.join();
  CHECK(in_order);
  CHECK(expected == kItems);
}

TEST_CASE("record ring: records wrap around the end intact, full by bytes or by count") {
  constexpr std::size_t kH = sizeof(RecordRing::Header);
  RecordRing ring(2 * kH + 50, 8);
  std::uint8_t out[64];
  RecordRing::Header h{};
  const std::string a(40, 'a'), b(30, 'b');
  CHECK(ring.push(1, 10, a.data(), a.size()));
  CHECK_FALSE(ring.push(2, 11, a.data(), a.size()));  // no room for a second one
  REQUIRE(ring.peek(h));
  CHECK(h.channel == 1);
  CHECK(h.t_ns == 10);
  CHECK(h.size == 40);
  ring.pop(h, out);
  CHECK(std::string(reinterpret_cast<char*>(out), 40) == a);
  // This one straddles the end of the byte array.
  CHECK(ring.push(3, 12, b.data(), b.size()));
  CHECK(ring.push(4, 13, b.data(), 5));
  CHECK_FALSE(ring.push(5, 14, nullptr, 0));  // not even a header fits now
  REQUIRE(ring.peek(h));
  ring.pop(h, out);
  CHECK(h.channel == 3);
  CHECK(std::string(reinterpret_cast<char*>(out), h.size) == b);
  REQUIRE(ring.peek(h));
  ring.pop(h, out);
  CHECK(h.channel == 4);
  CHECK(std::string(reinterpret_cast<char*>(out), h.size) == "bbbbb");
  CHECK_FALSE(ring.peek(h));
  CHECK(ring.records() == 0);

  RecordRing counted(4096, 2);
  CHECK(counted.push(1, 1, nullptr, 0));
  CHECK(counted.push(1, 2, nullptr, 0));
  CHECK_FALSE(counted.push(1, 3, nullptr, 0));  // bytes enough, but two records is the limit
  CHECK(counted.records() == 2);
}

TEST_CASE("recorder: both queues end up in one .slog in time order, meta first") {
  char dir_template[] = "/tmp/test_slantd-XXXXXX";
  REQUIRE(::mkdtemp(dir_template) != nullptr);
  const std::string path = std::string(dir_template) + "/run.slog";
  {
    Recorder rec(path, 1'000'000'000, 64);
    // Records queued before the file exists wait for it.
    REQUIRE(rec.loop_queue().push(3, 100, "nav-a", 5));
    REQUIRE(rec.scanner_queue().push(1, 50, "scip-1", 6));
    REQUIRE(rec.scanner_queue().push(1, 150, "scip-2", 6));
    REQUIRE(rec.loop_queue().push(5, 200, "event", 5));
    int asked = 0;
    rec.start([&](std::string& meta, bool) {
      if (++asked < 3) return false;  // the sensor has not answered PP yet
      meta = "[sensor]\nmodel = \"UTM-30LX\"\n";
      return true;
    });
    sleep_ns(200 * kMs);
    REQUIRE(rec.loop_queue().push(4, 300, "out", 3));
    rec.stop();
    CHECK(rec.counters().written.load() == 5);
    CHECK(rec.error().empty());
    CHECK(asked >= 3);
  }
  slog::Reader reader;
  REQUIRE(reader.open(path).ok);
  CHECK(std::string(reader.meta()).find("UTM-30LX") != std::string::npos);
  slog::Record r;
  std::vector<std::pair<std::int64_t, std::string>> got;
  while (reader.next(r)) got.emplace_back(r.t_ns, std::string(r.text()));
  const std::vector<std::pair<std::int64_t, std::string>> expected = {
      {50, "scip-1"}, {100, "nav-a"}, {150, "scip-2"}, {200, "event"}, {300, "out"}};
  CHECK(got == expected);
  std::remove(path.c_str());
  ::rmdir(dir_template);
}

TEST_CASE("recorder: a file that cannot be made is one clear error, the queues still drain") {
  Recorder rec("/nonexistent-dir/x.slog", 1'000'000'000, 16);
  rec.start([](std::string& meta, bool) {
    meta = "[sensor]\n";
    return true;
  });
  for (int i = 0; i < 40; ++i) {
    rec.loop_queue().push(3, i, "x", 1);  // some may be refused while the queue is full
    sleep_ns(2 * kMs);
  }
  sleep_ns(100 * kMs);
  CHECK(rec.open_failed());
  CHECK(rec.loop_queue().records() == 0);
  rec.stop();
  CHECK(rec.error().find("/nonexistent-dir/x.slog") != std::string::npos);
}

TEST_CASE("outputs: DISTANCE_SENSOR range and covariance") {
  CHECK(height_range(12.0 * kDegToRad, 30.0).max_cm == 624);  // 30 m * sin 12 deg
  CHECK(height_range(6.0 * kDegToRad, 30.0).max_cm == 314);
  CHECK(height_range(12.0 * kDegToRad, 30.0).min_cm == 10);
  CHECK(covariance_cm2(0.0) == 255);
  CHECK(covariance_cm2(std::nan("")) == 255);
  CHECK(covariance_cm2(0.01) == 1);
  CHECK(covariance_cm2(0.05) == 25);
  CHECK(covariance_cm2(0.0001) == 1);
  CHECK(covariance_cm2(0.2) == 254);

  HeightEstimate h;
  h.status = HeightStatus::kValid;
  h.height_m = 2.346;
  h.sigma_m = 0.03;
  const HeightRange range = height_range(12.0 * kDegToRad, 30.0);
  const Eigen::Quaterniond level = Eigen::Quaterniond::Identity();
  const mavlink::DistanceSensor m = distance_sensor_message(h, level, 123'456'789'000, range);
  CHECK(m.time_boot_ms == 123'456);
  CHECK(m.current_distance_cm == 235);
  CHECK(m.min_distance_cm == 10);
  CHECK(m.max_distance_cm == 624);
  CHECK(m.covariance_cm2 == 9);
  CHECK(m.signal_quality_pct == 89);  // sigma 0.03 m
  CHECK(m.orientation == mavlink::kMavSensorRotationPitch270);
  CHECK(m.type == mavlink::kMavDistanceSensorLaser);
  h.height_m = 8.0;
  CHECK(distance_sensor_message(h, level, 0, range).current_distance_cm == 624);
  h.height_m = 0.02;
  CHECK(distance_sensor_message(h, level, 0, range).current_distance_cm == 10);
}

TEST_CASE("outputs: DISTANCE_SENSOR signal quality from sigma") {
  // 100 - 90 ln(sigma / 0.02) / ln 25 between 0.02 m and 0.5 m.
  CHECK(signal_quality_pct(0.005) == 100);
  CHECK(signal_quality_pct(0.02) == 100);
  CHECK(signal_quality_pct(0.05) == 74);  // ln 2.5 / ln 25 = 0.285
  CHECK(signal_quality_pct(0.1) == 55);   // ln 5 / ln 25 = 0.5
  CHECK(signal_quality_pct(0.2) == 36);   // ln 10 / ln 25 = 0.715
  CHECK(signal_quality_pct(0.5) == 10);
  CHECK(signal_quality_pct(3.0) == 10);
  // Unknown sigma: 0, MAVLink's "unknown" (never 1, "invalid").
  CHECK(signal_quality_pct(0.0) == 0);
  CHECK(signal_quality_pct(-0.1) == 0);
  CHECK(signal_quality_pct(std::nan("")) == 0);
  CHECK(signal_quality_pct(std::numeric_limits<double>::infinity()) == 0);
  // Monotonic: never rises with sigma, never below 10 while sigma is known.
  int last = 100;
  for (double sigma = 0.001; sigma < 2.0; sigma *= 1.01) {
    const int q = signal_quality_pct(sigma);
    CHECK(q <= last);
    CHECK(q >= 10);
    last = q;
  }
}

TEST_CASE("outputs: DISTANCE_SENSOR is the distance along body z, height / cos(tilt)") {
  HeightEstimate h;
  h.status = HeightStatus::kValid;
  h.sigma_m = 0.05;
  const HeightRange range = height_range(12.0 * kDegToRad, 30.0);
  const auto attitude = [](double roll_deg, double pitch_deg, double yaw_deg) {
    return Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * kDegToRad, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(pitch_deg * kDegToRad, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(roll_deg * kDegToRad, Eigen::Vector3d::UnitX()));
  };
  // Rolled 20 deg, 2 m above the ground: 200 / cos 20 deg = 212.84 cm.
  h.height_m = 2.0;
  const Eigen::Quaterniond rolled = attitude(20.0, 0.0, 0.0);
  CHECK(body_z_distance_m(2.0, rolled) == Approx(2.0 / std::cos(20.0 * kDegToRad)));
  mavlink::DistanceSensor m = distance_sensor_message(h, rolled, 0, range);
  CHECK(m.current_distance_cm == 213);
  CHECK(m.current_distance_cm == std::lround(200.0 / std::cos(20.0 * kDegToRad)));
  // What an autopilot does with it: times R(2,2) gives the height back.
  CHECK(m.current_distance_cm * rolled.toRotationMatrix()(2, 2) == Approx(200.0).margin(0.5));
  // Heading does not matter; pitch and roll together: cos(tilt) = cos(roll) cos(pitch).
  CHECK(distance_sensor_message(h, attitude(20.0, 0.0, 135.0), 0, range).current_distance_cm == 213);
  CHECK(distance_sensor_message(h, attitude(-20.0, 0.0, 0.0), 0, range).current_distance_cm == 213);
  h.height_m = 3.0;
  CHECK(distance_sensor_message(h, attitude(10.0, -15.0, 40.0), 0, range).current_distance_cm ==
        315);  // 300 / (cos 10 deg cos 15 deg) = 315.37
  CHECK(distance_sensor_message(h, attitude(0.0, 0.0, 0.0), 0, range).current_distance_cm == 300);
  // Clamped into the range: 6.00 m rolled 20 deg is 6.39 m along body z, above 6.24 m.
  h.height_m = 6.0;
  CHECK(distance_sensor_message(h, rolled, 0, range).current_distance_cm == 624);
  h.height_m = 0.05;
  CHECK(distance_sensor_message(h, rolled, 0, range).current_distance_cm == 10);
  // Body z pointing up: no distance (NaN), sent as max + 1, which both autopilots reject.
  h.height_m = 2.0;
  const Eigen::Quaterniond upside_down = attitude(180.0, 0.0, 0.0);
  CHECK(std::isnan(body_z_distance_m(2.0, upside_down)));
  CHECK(distance_sensor_message(h, upside_down, 0, range).current_distance_cm == 625);
  // Quality and covariance go with the sigma, not the tilt.
  m = distance_sensor_message(h, rolled, 0, range);
  CHECK(m.signal_quality_pct == 74);
  CHECK(m.covariance_cm2 == 25);
}

TEST_CASE("outputs: OBSTACLE_DISTANCE puts a box in the sectors it covers, seen from the nose") {
  BoxMerger boxes;
  boxes.begin_scan(1);
  // A pillar-like box 5 m ahead, 3 m to the right, from the ground up to 3 m.
  add_box(boxes, {5.0, 2.9, -3.0}, {5.2, 3.1, 0.0});
  boxes.end_scan(Eigen::Vector3d::Zero());
  REQUIRE(boxes.size() == 1);
  const SectorConfig cfg;
  mavlink::ObstacleDistance od;

  obstacle_distance_message(boxes, pose_at(0, 0, -2, 0), 2'000'000'000, cfg, od);
  CHECK(od.time_usec == 2'000'000);
  CHECK(od.increment_deg == 5);
  CHECK(od.frame == mavlink::kMavFrameBodyFrd);
  CHECK(od.max_distance_cm == 3000);
  // Nearest corner (5.0, 2.9): 5.78 m at 30.1 deg; the far corners reach 31.8 deg: sector 6.
  CHECK(od.distances_cm[6] == 578);
  CHECK(od.distances_cm[5] == 3001);
  CHECK(od.distances_cm[7] == 3001);
  CHECK(od.distances_cm[0] == 3001);    // ahead: nothing
  CHECK(od.distances_cm[27] == 3001);   // 135 deg: the edge of the field of view
  CHECK(od.distances_cm[28] == 65535);  // 140 deg: behind, never scanned
  CHECK(od.distances_cm[36] == 65535);
  CHECK(od.distances_cm[45] == 3001);   // 225 deg = -135 deg

  // Heading east, the same box is 58.9 deg to the left: sector 72 - 12 = 60.
  obstacle_distance_message(boxes, pose_at(0, 0, -2, 90), 0, cfg, od);
  CHECK(od.distances_cm[60] == 578);
  CHECK(od.distances_cm[6] == 3001);

  // 10 m up, the box is no obstacle at this height: the scan plane passes it at 8.9 m,
  // far above its top at 3 m, so that top is its real one.
  obstacle_distance_message(boxes, pose_at(0, 0, -10, 0), 0, cfg, od);
  CHECK(od.distances_cm[6] == 3001);

  // Inside its footprint: everywhere, at the shortest distance.
  obstacle_distance_message(boxes, pose_at(5.1, 3.0, -1, 0), 0, cfg, od);
  for (std::uint16_t v : od.distances_cm) CHECK(v == 10);
}

TEST_CASE("outputs: OBSTACLE_DISTANCE counts a box whose top the scan plane is still climbing") {
  // Flying at 3 m, kappa 12 deg: 5.1 m ahead the scan plane is 1.92 m above the ground.
  SectorConfig cfg;
  BoxMerger low;
  low.begin_scan(1);
  add_box(low, {5.0, -0.1, -1.0}, {5.2, 0.1, 0.0});  // 1 m tall: its top seen, 2 m below us
  low.end_scan(Eigen::Vector3d::Zero());
  mavlink::ObstacleDistance od;
  obstacle_distance_message(low, pose_at(0, 0, -3, 0), 0, cfg, od);
  CHECK(od.distances_cm[0] == 3001);
  BoxMerger tall;
  tall.begin_scan(1);
  add_box(tall, {5.0, -0.1, -1.8}, {5.2, 0.1, 0.0});  // seen up to 1.8 m: where the plane is
  tall.end_scan(Eigen::Vector3d::Zero());
  obstacle_distance_message(tall, pose_at(0, 0, -3, 0), 0, cfg, od);
  CHECK(od.distances_cm[0] == 500);
  // Pitched 10 deg nose up, the plane passes 2.82 m above the ground there, well over the
  // top at 1.8 m: that top is real.
  Pose pitched = pose_at(0, 0, -3, 0);
  pitched.q_ned_body = quaternion_from_euler(0.0, 10.0 * kDegToRad, 0.0);
  obstacle_distance_message(tall, pitched, 0, cfg, od);
  CHECK(od.distances_cm[0] == 3001);
}

TEST_CASE("outputs: OBSTACLE_DISTANCE keeps the nearer of two boxes in a sector") {
  BoxMerger boxes;
  boxes.begin_scan(1);
  add_box(boxes, {10.0, -0.1, -3.0}, {10.2, 0.1, 0.0});
  add_box(boxes, {4.0, -0.1, -3.0}, {4.2, 0.1, 0.0});
  boxes.end_scan(Eigen::Vector3d::Zero());
  REQUIRE(boxes.size() == 2);
  mavlink::ObstacleDistance od;
  obstacle_distance_message(boxes, pose_at(0, 0, -2, 0), 0, SectorConfig{}, od);
  CHECK(od.distances_cm[0] == 400);
  // The near box spans +-1.4 deg, within sector 0; nothing next to it.
  CHECK(od.distances_cm[1] == 3001);
  CHECK(od.distances_cm[71] == 3001);
}

TEST_CASE("outputs: SLANT_OBSTACLE_BOX carries the box as it is") {
  BoxMerger boxes;
  boxes.begin_scan(1);
  add_box(boxes, {1.0, 2.0, -1.0}, {1.1, 2.1, -0.9});
  boxes.end_scan(Eigen::Vector3d::Zero());
  REQUIRE(boxes.size() == 1);
  const Box& b = boxes[0];
  const mavlink::ObstacleBox m = box_message(b, 5'000'000'000, 3, mavlink::kBoxGatePillar);
  CHECK(m.time_usec == 5'000'000);
  CHECK(m.count == 3);
  CHECK(m.id == b.id);
  CHECK(m.hits == 27);  // 3 x 3 x 3 points
  CHECK(m.min_ned[0] == Approx(1.0));
  CHECK(m.max_ned[1] == Approx(2.1));
  CHECK(m.centroid_ned[2] == Approx(-0.95));
  CHECK(m.flags == mavlink::kBoxGatePillar);
}

TEST_CASE("outputs: the paper's gate: tentative, confirmed, passed, a new id for a new gate") {
  GateOutput::Config cfg;
  cfg.confirm_scans = 3;
  GateOutput t(cfg);
  ScanResult r;
  r.gate.found = true;
  r.gate.best.left_id = 4;
  r.gate.best.right_id = 9;
  r.gate.best.left_ned = Eigen::Vector3d(0, -3, -2.4);
  r.gate.best.right_ned = Eigen::Vector3d(0, 3, -2.4);
  r.gate.best.hits = 100;
  r.gate.center_ned = Eigen::Vector3d(0, 0, -2.4);
  r.gate.passage_ne = Eigen::Vector2d(1, 0);
  r.gate.width_m = 6.0;
  CHECK_FALSE(t.has_gate());
  for (int k = 0; k < 3; ++k) {
    r.t_ns = k * 25 * kMs;
    r.pose.p_ned = Eigen::Vector3d(-10 + k, 0, -3);
    t.update(r, GateMethod::kPaper);
    CHECK(t.state() == (k < 2 ? mavlink::GateState::kTentative : mavlink::GateState::kConfirmed));
  }
  CHECK(t.track_id() == 1);
  r.pose.p_ned = Eigen::Vector3d(0.5, 1.0, -3);  // through the opening
  t.update(r, GateMethod::kPaper);
  CHECK(t.state() == mavlink::GateState::kPassed);
  BoxMerger boxes;
  const mavlink::Gate m = t.message(boxes);
  CHECK(m.id == 1);
  CHECK(m.width_m == Approx(6.0));
  CHECK(m.confidence == Approx(0.5));  // 100 of 200 hits
  CHECK(m.waypoint_ned[2] == Approx(-3.0));
  CHECK(m.approach_yaw_rad == Approx(0.0));
  CHECK(m.left_ned[1] == Approx(-3.0));
  // A gate elsewhere is a new track.
  r.gate.center_ned = Eigen::Vector3d(30, 0, -2.4);
  t.update(r, GateMethod::kPaper);
  CHECK(t.track_id() == 2);
  CHECK(t.state() == mavlink::GateState::kTentative);
  // Not seen for more than a second: gone.
  r.gate.found = false;
  r.t_ns += 1100 * kMs;
  t.update(r, GateMethod::kPaper);
  CHECK_FALSE(t.has_gate());
}

TEST_CASE("outputs: the tracker's gate is reported with its own states and waypoint") {
  GateOutput t;
  ScanResult r;
  r.tracked.state = slant::GateState::kConfirmed;
  r.tracked.left_id = 2;
  r.tracked.right_id = 5;
  r.tracked.left_ned = Eigen::Vector3d(0, -3, 0);
  r.tracked.right_ned = Eigen::Vector3d(0, 3, 0);
  r.tracked.center_ned = Eigen::Vector3d(0, 0, -3);
  r.tracked.normal_ne = Eigen::Vector2d(1, 0);
  r.tracked.width_m = 6.0;
  r.tracked.confidence = 400;
  r.tracked.waypoint_ned = Eigen::Vector3d(0, 0, -3);
  r.tracked.approach_yaw_rad = 0.25;
  t.update(r, GateMethod::kTracker);
  BoxMerger boxes;
  const mavlink::Gate m = t.message(boxes);
  CHECK(m.state == mavlink::GateState::kConfirmed);
  CHECK(m.id == 1);
  CHECK(m.left_ned[2] == Approx(0.0));
  CHECK(m.confidence == Approx(1.0));
  CHECK(m.hits == 400);
  CHECK(m.approach_yaw_rad == Approx(0.25));
  CHECK(t.left_id() == 2);
  r.tracked.state = slant::GateState::kPassed;
  t.update(r, GateMethod::kTracker);
  CHECK(t.state() == mavlink::GateState::kPassed);
  CHECK(t.track_id() == 1);
  r.tracked.state = slant::GateState::kNone;
  t.update(r, GateMethod::kTracker);
  CHECK_FALSE(t.has_gate());
}
