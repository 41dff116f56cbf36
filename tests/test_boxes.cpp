#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "slant/boxes.hpp"

using namespace slant;

namespace {
const Box* find_box_containing(const BoxMerger& m, const Eigen::Vector3d& p) {
  for (int i = 0; i < m.size(); ++i) {
    const Box& b = m[i];
    if ((p.array() >= b.min_ned.array()).all() && (p.array() <= b.max_ned.array()).all()) return &b;
  }
  return nullptr;
}
}  // namespace

TEST_CASE("a box grows to hold points inside its shell") {
  BoxMerger m;
  m.begin_scan(1);
  const std::uint32_t id = m.add_point(Eigen::Vector3d(10, 0, -1));
  CHECK(m.add_point(Eigen::Vector3d(10.05, 0.02, -1.08)) == id);  // inside the 0.1 m shell
  CHECK(m.add_point(Eigen::Vector3d(10.12, 0.02, -1.08)) == id);  // 0.07 beyond the grown box
  m.end_scan(Eigen::Vector3d::Zero());
  REQUIRE(m.size() == 1);
  const Box& b = m[0];
  CHECK(b.hits == 3);
  CHECK(b.min_ned.x() == Approx(10.0));
  CHECK(b.max_ned.x() == Approx(10.12));
  CHECK(b.min_ned.z() == Approx(-1.08));
  CHECK(b.centroid().x() == Approx((10 + 10.05 + 10.12) / 3));
}

TEST_CASE("a point outside every shell starts a new box") {
  BoxMerger m;
  m.begin_scan(1);
  const std::uint32_t a = m.add_point(Eigen::Vector3d(10, 0, -1));
  const std::uint32_t b = m.add_point(Eigen::Vector3d(10.11, 0, -1));  // 0.11 > 0.1 shell
  CHECK(a != b);
  m.end_scan(Eigen::Vector3d::Zero());
  // 0.11 apart is not closer than the combining threshold 0.1: they stay two.
  CHECK(m.size() == 2);
}

TEST_CASE("boxes 0.2 m apart stay separate, boxes 0.05 m apart merge") {
  BoxMerger m;
  m.begin_scan(1);
  for (int i = 0; i <= 5; ++i) m.add_point(Eigen::Vector3d(10, 0, -0.1 * i));      // box A: a vertical line
  for (int i = 0; i <= 5; ++i) m.add_point(Eigen::Vector3d(10.2, 0, -0.1 * i));    // box B: 0.2 m beside it
  m.end_scan(Eigen::Vector3d::Zero());
  REQUIRE(m.size() == 2);

  // Two boxes that grow toward each other in one scan, in an order that keeps
  // them apart while points arrive, must merge at the end of the scan.
  BoxMerger n;
  n.begin_scan(1);
  const std::uint32_t first = n.add_point(Eigen::Vector3d(20, 5, -1));
  n.add_point(Eigen::Vector3d(20.3, 5, -1));
  n.add_point(Eigen::Vector3d(20.22, 5, -1));  // grows B toward A
  n.add_point(Eigen::Vector3d(20.09, 5, -1));  // grows A: gap 0.13 ... 0.05 after both
  n.add_point(Eigen::Vector3d(20.15, 5, -1));  // joins one of them; gap closes below 0.1
  n.end_scan(Eigen::Vector3d::Zero());
  REQUIRE(n.size() == 1);
  CHECK(n[0].hits == 5);
  CHECK(n[0].id == first);  // the merge keeps the older id
  CHECK(n[0].min_ned.x() == Approx(20.0));
  CHECK(n[0].max_ned.x() == Approx(20.3));
  CHECK(n.boxes_merged() == 1);
}

TEST_CASE("a pillar scanned over many scans is one box with all its hits") {
  BoxMerger m;
  // Scan line climbing a 0.1 m pillar: 2 hits per scan, 2.7 cm higher each scan.
  for (int s = 0; s < 100; ++s) {
    m.begin_scan(s);
    const double z = -0.15 - 0.027 * s;
    m.add_point(Eigen::Vector3d(0.0, -3.02, z));
    m.add_point(Eigen::Vector3d(0.0, -2.98, z));
    m.end_scan(Eigen::Vector3d(-14 + 0.125 * s, 0, -3));
  }
  REQUIRE(m.size() == 1);
  CHECK(m[0].hits == 200);
  CHECK(m[0].centroid().y() == Approx(-3.0).margin(1e-9));
  CHECK(m[0].size().z() == Approx(0.027 * 99).margin(1e-9));
}

TEST_CASE("box memory is bounded over a long flight and lookups still work") {
  BoxConfig config;
  config.capacity = 512;
  config.retire_distance_m = 40.0;
  BoxMerger m(config);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> lateral(-10.0, 10.0);
  // 30 km of flight, an obstacle point cloud every 0.5 m: far more boxes than the pool.
  for (int s = 0; s < 60000; ++s) {
    const double n = 0.5 * s;
    m.begin_scan(s);
    const Eigen::Vector3d p(n + 14.0, lateral(rng), -0.5);
    m.add_point(p);
    m.add_point(p + Eigen::Vector3d(0.01, 0.01, -0.05));
    m.end_scan(Eigen::Vector3d(n, 0, -3));
    REQUIRE(m.size() <= 512);
  }
  CHECK(m.boxes_retired() > 50000);
  // Near boxes are still found: a point into the newest box's shell joins it.
  const Box* newest = nullptr;
  for (int i = 0; i < m.size(); ++i) {
    if (newest == nullptr || m[i].id > newest->id) newest = &m[i];
  }
  REQUIRE(newest != nullptr);
  const std::uint32_t id = newest->id;
  m.begin_scan(60001);
  CHECK(m.add_point(newest->max_ned + Eigen::Vector3d(0.05, 0.0, 0.0)) == id);
  m.end_scan(Eigen::Vector3d(0.5 * 59999, 0, -3));
  // Every box left is within the retire distance of the aircraft.
  for (int i = 0; i < m.size(); ++i) CHECK(m[i].max_ned.x() > 0.5 * 59999 - 40.5);
}

TEST_CASE("index lookups stay short however far the flight goes") {
  // Two fence lines along the flight (fixed east, every 0.5 m north): the cells
  // differ in x only, which a hash of the key's low bits would pile into one
  // probe chain growing with the distance flown.
  BoxMerger m;  // default capacity and retirement
  const auto probes_per_lookup = [&m](std::uint64_t lookups0, std::uint64_t probes0) {
    return static_cast<double>(m.index_probes() - probes0) /
           static_cast<double>(std::max<std::uint64_t>(1, m.index_lookups() - lookups0));
  };
  std::uint64_t lookups0 = 0, probes0 = 0;
  double first = 0.0;
  for (int s = 0; s < 40000; ++s) {  // 20 km
    const double n = 0.5 * s;
    m.begin_scan(s);
    m.add_point(Eigen::Vector3d(n + 14.0, 5.0, -0.5));
    m.add_point(Eigen::Vector3d(n + 14.0, -5.0, -0.5));
    m.end_scan(Eigen::Vector3d(n, 0, -3));
    if (s == 1000) {
      first = probes_per_lookup(0, 0);
    }
    if (s == 39000) {
      lookups0 = m.index_lookups();
      probes0 = m.index_probes();
    }
  }
  const double last = probes_per_lookup(lookups0, probes0);
  INFO("probes per lookup: first 1000 scans " << first << ", last 1000 " << last);
  CHECK(first < 2.0);
  CHECK(last < 2.0);
}

TEST_CASE("a large box (wall) is found and merged like any other") {
  BoxMerger m;
  m.begin_scan(1);
  // A 20 m wall along east, points every 5 cm: one box, larger than the index's per-box limit.
  std::uint32_t id = 0;
  for (int i = 0; i <= 400; ++i) id = m.add_point(Eigen::Vector3d(30, -10 + 0.05 * i, -1));
  m.end_scan(Eigen::Vector3d::Zero());
  REQUIRE(m.size() == 1);
  CHECK(m[0].size().y() == Approx(20.0));
  m.begin_scan(2);
  CHECK(m.add_point(Eigen::Vector3d(30.05, 9.95, -1.02)) == id);
  const Box* wall = find_box_containing(m, Eigen::Vector3d(30, 0, -1));
  REQUIRE(wall != nullptr);
  CHECK(wall->hits == 402);
}

TEST_CASE("box gap is the largest per-axis separation") {
  Box a, b;
  a.min_ned = Eigen::Vector3d(0, 0, 0);
  a.max_ned = Eigen::Vector3d(1, 1, 1);
  b.min_ned = Eigen::Vector3d(1.2, 0.5, 0.5);
  b.max_ned = Eigen::Vector3d(2, 2, 2);
  CHECK(box_gap(a, b) == Approx(0.2));
  b.min_ned.x() = 0.5;
  CHECK(box_gap(a, b) == Approx(0.0));
}

namespace {
double horizontal_gap(const Box& b, const Eigen::Vector3d& p) {
  const double dn = std::max({b.min_ned.x() - p.x(), 0.0, p.x() - b.max_ned.x()});
  const double de = std::max({b.min_ned.y() - p.y(), 0.0, p.y() - b.max_ned.y()});
  return std::hypot(dn, de);
}
}  // namespace

TEST_CASE("boxes are retired at the very scan they get too far, however rarely their distance is looked at") {
  // Boxes 2 m apart (never merging) along a field; the aircraft flies back and
  // forth over it, 0.3 m per scan, sometimes jumping. After every scan the boxes
  // alive are exactly those within the retire distance of every position since
  // they were made.
  BoxConfig cfg;
  cfg.retire_distance_m = 15.0;
  BoxMerger m(cfg);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.04, 0.04);
  std::vector<std::uint32_t> expected;  // ids alive in the reference
  std::vector<Eigen::Vector3d> where;   // their (single) points
  double n = 0.0, dir = 1.0;
  int retired = 0;
  for (int scan = 0; scan < 3000; ++scan) {
    n += dir * 0.3;
    if (n > 60.0 || n < -60.0) dir = -dir;
    if (scan % 701 == 700) n += 25.0 * dir;  // a jump
    const Eigen::Vector3d aircraft(n, 3.0 * std::sin(scan * 0.01), -3.0);
    m.begin_scan(scan);
    if (scan % 3 == 0) {
      // a new box somewhere near the aircraft, on a 2 m lattice
      const Eigen::Vector3d p(2.0 * std::round((n + 10.0 * jitter(rng) / 0.04) / 2.0) + jitter(rng),
                              2.0 * std::round(8.0 * jitter(rng) / 0.04 / 2.0) + jitter(rng), -1.0);
      bool taken = false;
      for (const Eigen::Vector3d& q : where) taken = taken || (q - p).head<2>().norm() < 1.0;
      if (!taken) {
        expected.push_back(m.add_point(p));
        where.push_back(p);
      }
    }
    m.end_scan(aircraft);
    for (std::size_t k = expected.size(); k-- > 0;) {
      Box probe;
      probe.min_ned = probe.max_ned = where[k];
      if (horizontal_gap(probe, aircraft) > cfg.retire_distance_m) {
        expected.erase(expected.begin() + static_cast<std::ptrdiff_t>(k));
        where.erase(where.begin() + static_cast<std::ptrdiff_t>(k));
        ++retired;
      }
    }
    REQUIRE(m.size() == static_cast<int>(expected.size()));
    for (int i = 0; i < m.size(); ++i) {
      CHECK(std::find(expected.begin(), expected.end(), m[i].id) != expected.end());
    }
  }
  CHECK(retired > 100);
  CHECK(m.boxes_retired() == static_cast<std::uint64_t>(retired));
  // Far fewer distances looked at than one per box and scan.
  CHECK(static_cast<double>(m.retire_checks()) < 0.1 * 3000.0 * 20.0);
}

TEST_CASE("an object flown over lap after lap costs the same per scan in the last lap as in the first") {
  // Twelve posts and a wall hit again on every lap, with fresh noise: their
  // boxes grow to their full size in the first lap and are met again and again.
  // The merge test's candidates and the distance checks per scan do not grow
  // with the laps, nor do the index's probes per lookup.
  BoxMerger m;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.01);
  constexpr int kLaps = 7, kScansPerLap = 400;
  std::uint64_t candidates[kLaps] = {}, checks[kLaps] = {};
  int alive_last_scan_of_lap[kLaps] = {};
  std::int64_t scan = 0;
  for (int lap = 0; lap < kLaps; ++lap) {
    const std::uint64_t c0 = m.merge_candidates(), r0 = m.retire_checks();
    for (int k = 0; k < kScansPerLap; ++k, ++scan) {
      const double t = 2.0 * 3.14159265358979 * k / kScansPerLap;
      const Eigen::Vector3d aircraft(12.0 * std::cos(t), 12.0 * std::sin(t), -3.0);
      m.begin_scan(scan);
      for (int post = 0; post < 12; ++post) {
        const double a = 2.0 * 3.14159265358979 * post / 12;
        const Eigen::Vector3d base(6.0 * std::cos(a), 6.0 * std::sin(a), 0.0);
        for (int h = 0; h < 6; ++h) {
          m.add_point(base + Eigen::Vector3d(noise(rng), noise(rng), -0.3 * h - 0.3 * static_cast<double>((scan + h) % 4) / 4.0));
        }
      }
      for (int w = 0; w < 20; ++w) {  // a wall along east at n = -2
        m.add_point(Eigen::Vector3d(-2.0 + noise(rng), -1.0 + 0.1 * w + noise(rng), -1.0 - 0.5 * static_cast<double>((scan + w) % 3)));
      }
      m.end_scan(aircraft);
    }
    candidates[lap] = m.merge_candidates() - c0;
    checks[lap] = m.retire_checks() - r0;
    alive_last_scan_of_lap[lap] = m.size();
  }
  INFO("merge candidates per lap: " << candidates[0] << " ... " << candidates[kLaps - 1]);
  // The first lap builds the boxes; from the second on the work per lap is flat.
  CHECK(static_cast<double>(candidates[kLaps - 1]) <= 1.05 * static_cast<double>(candidates[1]) + 50.0);
  CHECK(static_cast<double>(checks[kLaps - 1]) <= 1.05 * static_cast<double>(checks[1]) + 50.0);
  CHECK(alive_last_scan_of_lap[kLaps - 1] == alive_last_scan_of_lap[1]);
  CHECK(static_cast<double>(m.index_probes()) / static_cast<double>(m.index_lookups()) < 2.0);
}
