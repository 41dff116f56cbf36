#include <algorithm>
#include <cmath>

#include <catch2/catch.hpp>

#include "slant/gate_tracker.hpp"

using namespace slant;

namespace {
// One scan's hits on a pillar at (n, e) whose scan line has climbed to
// `height` above the ground, which lies at down coordinate ground_d there.
void hit_pillar(BoxMerger& m, double n, double e, double height, double ground_d = 0.0) {
  m.add_point(Eigen::Vector3d(n - 0.05, e - 0.02, ground_d - height), Eigen::Vector2d(1, 0), height);
  m.add_point(Eigen::Vector3d(n - 0.05, e + 0.02, ground_d - height), Eigen::Vector2d(1, 0), height);
}

struct Scene {
  BoxMerger boxes;
  GateTracker tracker;
  std::int64_t scan = 0;
  // Flies north at 5 m/s from n0; pillars get hit once the scan line (14 m ahead) reaches them.
  template <typename Extra>
  const TrackedGate& step(double aircraft_n, Extra extra) {
    ++scan;
    boxes.begin_scan(scan);
    extra(boxes, aircraft_n, scan);
    boxes.end_scan(Eigen::Vector3d(aircraft_n, 0, -3));
    return tracker.update(boxes, Eigen::Vector3d(aircraft_n, 0, -3), Eigen::Vector2d(1, 0), scan,
                          scan * 25'000'000);
  }
};

// How high the scan line stands on something at north 0, seen from
// aircraft_n: it meets the ground 14.1 m ahead and climbs at tan(12 deg) as
// the aircraft comes closer; false while it has not reached north 0.
bool scan_line_height(double aircraft_n, double& height) {
  const double ahead = 0.0 - aircraft_n;
  if (ahead >= 14.1) return false;
  height = 0.15 + (14.1 - ahead) * 0.2126;
  return true;
}

void gate_pillars(BoxMerger& m, double aircraft_n, std::int64_t) {
  double h = 0.0;
  if (scan_line_height(aircraft_n, h)) {
    hit_pillar(m, 0.0, -3.0, h);
    hit_pillar(m, 0.0, 3.0, h);
  }
}

// Flies 120 scans north from n = -16 over a scene whose hits at north 0 are
// added by hits(boxes, scan line height, aircraft north); returns how many
// scans reported a gate.
template <typename Hits>
int scans_with_gate(Hits hits, const GateTrackerConfig& config = {}) {
  Scene s;
  s.tracker = GateTracker(config);
  int reported = 0;
  for (int k = 0; k < 120; ++k) {
    const double n = -16.0 + 0.125 * k;
    const TrackedGate& g = s.step(n, [&hits](BoxMerger& m, double aircraft_n, std::int64_t) {
      double h = 0.0;
      if (scan_line_height(aircraft_n, h)) hits(m, h, aircraft_n);
    });
    if (g.reported()) ++reported;
  }
  return reported;
}
}  // namespace

TEST_CASE("a gate of two pillars is tentative, then confirmed, then passed") {
  Scene s;
  GateState seen = GateState::kNone;
  double confirmed_at = 0, tentative_at = 0;
  for (int k = 0; k < 200; ++k) {
    const double n = -16.0 + 0.125 * k;
    const TrackedGate& g = s.step(n, gate_pillars);
    if (g.state == GateState::kTentative && seen == GateState::kNone) tentative_at = -n;
    if (g.state == GateState::kConfirmed && seen != GateState::kConfirmed) {
      confirmed_at = -n;
      CHECK(g.left_ned.y() == Approx(-3.0).margin(0.03));
      CHECK(g.right_ned.y() == Approx(3.0).margin(0.03));
      CHECK(g.center_ned.x() == Approx(0.0).margin(0.03));  // near face + half the width
      CHECK(g.width_m == Approx(6.0).margin(0.05));
      CHECK(g.normal_ne.x() == Approx(1.0).margin(1e-3));
      CHECK(g.waypoint_ned.z() == Approx(-3.0).margin(1e-6));  // 3 m above the ground at the gate
      CHECK(g.approach_yaw_rad == Approx(0.0).margin(1e-3));
    }
    if (g.state == GateState::kPassed) {
      CHECK(n > 0.0);
      CHECK(n < 0.2);
      seen = g.state;
      break;
    }
    if (g.state != GateState::kNone) seen = g.state;
  }
  CHECK(seen == GateState::kPassed);
  CHECK(tentative_at > 13.0);
  CHECK(confirmed_at > 12.5);
  CHECK(confirmed_at < tentative_at);
}

TEST_CASE("decoys do not make a gate: 5 m pair, pair off the path, flags in the air, low bumps") {
  const int reported = scans_with_gate([](BoxMerger& m, double h, double aircraft_n) {
    const double ahead = 0.0 - aircraft_n;
    hit_pillar(m, 0.0, -2.5, h);  // 5 m apart: wrong spacing
    hit_pillar(m, 0.0, 2.5, h);
    hit_pillar(m, 0.0, 9.0, h);   // 6 m apart but 12 m to the side of the path
    hit_pillar(m, 0.0, 15.0, h);
    // A flag pair 6 m apart hanging 1.5 m above the ground.
    const double flag = 1.5 + 0.01 * (static_cast<int>(ahead * 8) % 10);
    m.add_point(Eigen::Vector3d(0.0, -9.0, -flag), Eigen::Vector2d(1, 0), flag);
    m.add_point(Eigen::Vector3d(0.0, -3.0 - 0.5, -flag), Eigen::Vector2d(1, 0), flag);
    // Ground bumps 6 m apart: they stop growing at 0.12 m.
    const double bump = std::min(h, 0.12);
    m.add_point(Eigen::Vector3d(0.0, -6.0, -bump), Eigen::Vector2d(1, 0), bump);
    m.add_point(Eigen::Vector3d(0.0, 0.0, -bump), Eigen::Vector2d(1, 0), bump);
  });
  CHECK(reported == 0);
}

// Far ahead, attitude noise moves a whole scan line up or down by tenths of
// a metre: bumps of rough ground, each hit only just above its own scan's
// ground, then pile up into a column that looks tall in NED.
void noisy_bumps(BoxMerger& m, double h, double aircraft_n) {
  const double line_offset = 0.3 * std::sin(aircraft_n * 37.0);  // the scan's own error, +-0.3 m
  const double lift = 0.1 + 0.05 * std::min(h, 1.0);             // never over 0.15 m above its ground
  for (const double e : {-3.1, 2.9}) {
    m.add_point(Eigen::Vector3d(-0.05, e, -lift - line_offset), Eigen::Vector2d(1, 0), lift);
    m.add_point(Eigen::Vector3d(-0.05, e + 0.03, -lift - line_offset), Eigen::Vector2d(1, 0), lift);
  }
}

TEST_CASE("rough ground that attitude noise stacks into tall columns is not a gate") {
  CHECK(scans_with_gate(noisy_bumps) == 0);

  // The columns pass every other pillar test: what rejects them is that no
  // hit stood clearly above its own scan's ground.
  GateTrackerConfig lenient;
  lenient.min_core_lift_m = 0.0;
  CHECK(scans_with_gate(noisy_bumps, lenient) > 20);
}

TEST_CASE("the waypoint stands passage_height above the ground under the pillars") {
  // A field falling 0.4 m across the gate: the ground lies at down 0.2 under
  // the left pillar and 0.6 under the right one.
  Scene s;
  const TrackedGate* g = nullptr;
  for (int k = 0; k < 120; ++k) {
    g = &s.step(-16.0 + 0.125 * k, [](BoxMerger& m, double aircraft_n, std::int64_t) {
      double h = 0.0;
      if (scan_line_height(aircraft_n, h)) {
        hit_pillar(m, 0.0, -3.0, h, 0.2);
        hit_pillar(m, 0.0, 3.0, h, 0.6);
      }
    });
    if (g->state == GateState::kConfirmed) break;
  }
  REQUIRE(g->state == GateState::kConfirmed);
  CHECK(g->ground_d == Approx(0.4).margin(0.01));
  CHECK(g->waypoint_ned.z() == Approx(0.4 - 3.0).margin(0.01));
}

TEST_CASE("a gate approached 40 deg off its axis is a gate, 50 deg off is not") {
  const auto reported_at = [](double off_axis_deg) {
    const double a = off_axis_deg * 3.14159265358979 / 180.0;
    const double n = 3.0 * std::sin(a), e = 3.0 * std::cos(a);  // the pillar line turned by off_axis_deg
    return scans_with_gate([n, e](BoxMerger& m, double h, double) {
      hit_pillar(m, -n, -e, h);
      hit_pillar(m, n, e, h);
    });
  };
  CHECK(reported_at(40.0) > 20);
  CHECK(reported_at(50.0) == 0);
}

TEST_CASE("two short posts 6 m apart are dropped once the scan line has climbed over them") {
  Scene s;
  int reported = 0;
  double dropped_at = 0.0;  // distance ahead of the posts when it was taken back
  for (int k = 0; k < 100; ++k) {
    const double n = -16.0 + 0.125 * k;
    const TrackedGate& g = s.step(n, [](BoxMerger& m, double aircraft_n, std::int64_t) {
      double h = 0.0;
      if (scan_line_height(aircraft_n, h) && h < 0.8) {  // 0.8 m posts: hit until the line passes their tops
        hit_pillar(m, 0.0, -3.0, h);
        hit_pillar(m, 0.0, 3.0, h);
      }
    });
    if (g.reported()) ++reported;
    if (reported > 0 && !g.reported() && dropped_at == 0.0) dropped_at = -n;
  }
  CHECK(reported > 0);    // while the line climbed them they looked like pillars
  // Hit until 11 m ahead, then unseen for 4 + 40 scans (5.5 m): dropped
  // about 5.5 m ahead, where holding it would have reported it to the end.
  CHECK(reported < 70);
  CHECK(dropped_at == Approx(5.5).margin(0.5));
  CHECK(s.tracker.gate().state == GateState::kNone);
  CHECK_FALSE(s.tracker.last_reported().reported());
}

TEST_CASE("a confirmed gate is held while its pillars are out of view close by") {
  Scene s;
  bool passed = false;
  for (int k = 0; k < 200 && !passed; ++k) {
    const double n = -16.0 + 0.125 * k;
    // The pillars are lost 2.5 m before the gate (the rays that reach them
    // leave the sweep, or rain hides them): the gate is kept and passed.
    passed = s.step(n, [](BoxMerger& m, double aircraft_n, std::int64_t scan) {
      if (aircraft_n < -2.5) gate_pillars(m, aircraft_n, scan);
    }).state == GateState::kPassed;
  }
  CHECK(passed);
}

TEST_CASE("a gate is found among hundreds of bumps of rough ground seen before it") {
  Scene s;
  bool confirmed = false;
  for (int k = 0; k < 120 && !confirmed; ++k) {
    confirmed = s.step(-16.0 + 0.125 * k, [](BoxMerger& m, double aircraft_n, std::int64_t scan) {
      if (scan <= 3) {  // 400 bumps, each its own box of two hits, a metre apart
        for (int i = 0; i < 400; ++i) {
          const Eigen::Vector3d bump(-9.5 + (i / 20), -9.5 + (i % 20), -0.12);
          m.add_point(bump, Eigen::Vector2d(1, 0), 0.12);
          m.add_point(bump + Eigen::Vector3d(0.02, 0.0, 0.0), Eigen::Vector2d(1, 0), 0.12);
        }
      }
      gate_pillars(m, aircraft_n, scan);
    }).state == GateState::kConfirmed;
  }
  CHECK(confirmed);
}

TEST_CASE("a pillar line that does not face the approach is not a gate") {
  const int reported = scans_with_gate([](BoxMerger& m, double h, double) {
    hit_pillar(m, 0.0, 0.5, h);  // two pillars one behind the other along the path
    hit_pillar(m, 6.0, 0.5, h);
  });
  CHECK(reported == 0);
}

TEST_CASE("the pillar core ignores a flag merged into its box") {
  BoxMerger m;
  for (int s = 0; s < 40; ++s) {
    m.begin_scan(s);
    const double h = 0.15 + 0.027 * s;
    m.add_point(Eigen::Vector3d(-0.05, 2.99, -h), Eigen::Vector2d(1, 0), h);
    m.add_point(Eigen::Vector3d(-0.05, 3.02, -h), Eigen::Vector2d(1, 0), h);
    if (h > 0.6 && h < 1.0) {  // a 0.5 m flag on the pillar's outer side, hit by five rays
      for (int k = 0; k < 5; ++k) m.add_point(Eigen::Vector3d(-0.05, 3.10 + 0.09 * k, -h), Eigen::Vector2d(1, 0), h);
    }
    m.end_scan(Eigen::Vector3d(-14, 0, -3));
  }
  REQUIRE(m.size() == 1);
  const Box& b = m[0];
  CHECK(b.centroid().y() > 3.1);  // the box centroid is pulled out by the flag
  const PillarCore core = pillar_core(b, 0.1);
  REQUIRE(core.ok);
  CHECK(core.center_ne.y() == Approx(3.0).margin(0.03));
  CHECK(core.center_ne.x() == Approx(0.0).margin(0.01));  // near face at -0.05, + half the width
  CHECK(core.footprint_m <= 0.2);
  CHECK(core.extent_m() == Approx(0.027 * 39).margin(0.01));
  CHECK(core.lift_m == Approx(0.15 + 0.027 * 39).margin(0.01));
}
