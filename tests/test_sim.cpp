// The simulator: scenario loader, ray casting, flight truth, timing, determinism.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>

#include "slant/geometry.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/simulator.hpp"
#include "slant/sim/world.hpp"

using slant::sim::kNoHit;
using slant::sim::ObjectKind;
using slant::sim::parse_scenario;
using slant::sim::Scenario;
using slant::sim::ScenarioError;
using slant::sim::SimNav;
using slant::sim::SimScan;
using slant::sim::Simulator;
using slant::sim::World;
using Catch::Matchers::Contains;

// Counts heap allocations, to show that the warm simulation loop makes none.
#include "counting_new.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

std::string error_of(const std::string& toml) {
  try {
    parse_scenario(toml, "bad.toml");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "(no error)";
}

// A scenario without noise, flying north at 3 m over flat ground.
Scenario quiet_scenario() {
  Scenario s;
  s.sensor.range_sigma_m = 0.0;
  s.flight.waypoints = {{-10.0, 0.0, -3.0}, {0.0, 0.0, -3.0}};
  return s;
}

// Runs a whole simulation, calling on_scan / on_nav for each event.
template <typename OnScan, typename OnNav>
void run(const Scenario& s, OnScan on_scan, OnNav on_nav) {
  Simulator sim(s);
  auto scan = std::make_unique<SimScan>();
  SimNav nav{};
  Simulator::Event kind{};
  while (sim.next(kind, *scan, nav)) {
    if (kind == Simulator::Event::kScan) on_scan(*scan);
    else on_nav(nav);
  }
}

}  // namespace

// ---------------------------------------------------------------- scenario loader

TEST_CASE("scenario: an empty file gives every default of scenario.md") {
  const Scenario s = parse_scenario("", "empty.toml");
  CHECK(s.name == "imav2010-gate");
  CHECK(s.seed == 1);
  CHECK(s.duration_s == 0.0);
  CHECK(s.ground.slope_deg == 0.0);
  CHECK(s.ground.roughness_m == 0.0);
  CHECK(s.sensor.rate_hz == 40.0);
  CHECK(s.sensor.first_step == 0);
  CHECK(s.sensor.last_step == 1080);
  CHECK(s.sensor.range_sigma_m == 0.01);
  CHECK(s.sensor.max_range_m == 30.0);
  CHECK(s.sensor.min_range_m == 0.023);
  CHECK(s.sensor.dropout == 0.0);
  CHECK(s.sensor.timestamp_at == slant::sim::TimestampAt::kStep0);
  CHECK(s.sensor.clock_drift_ppm == 0.0);
  CHECK(s.mount.kappa_deg == 12.0);
  CHECK(s.mount.lever_arm_m == std::array<double, 3>{0.0, 0.0, 0.0});
  CHECK_FALSE(s.mount.upside_down);
  CHECK(s.nav.rate_hz == 50.0);
  CHECK(s.nav.attitude_sigma_deg == 0.0);
  CHECK(s.nav.latency_s == 0.0);
  CHECK(s.flight.speed_mps == 5.0);
  REQUIRE(s.flight.waypoints.size() == 2);
  CHECK(s.flight.waypoints[0] == std::array<double, 3>{-40.0, 0.0, -3.0});
  CHECK(s.flight.waypoints[1] == std::array<double, 3>{20.0, 0.0, -3.0});
  CHECK(s.flight.yaw_along_path);
  CHECK(s.flight.sway_period_s == 4.0);
  CHECK(s.objects.empty());
  CHECK_FALSE(s.gate.present);
  CHECK(s.file == "empty.toml");
}

TEST_CASE("scenario: every key is read") {
  const Scenario s = parse_scenario(R"(
name = "t"
seed = 7
duration_s = 3
[ground]
slope_deg = 5
slope_dir_deg = 90.0
roughness_m = 0.05
[sensor]
rate_hz = 20
first_step = 100
last_step = 980
range_sigma_m = 0.02
max_range_m = 25
min_range_m = 0.1
dropout = 0.01
timestamp_at = "rear"
clock_drift_ppm = 50
[mount]
kappa_deg = 6
lever_arm_m = [0.1, 0.0, 0.05]
upside_down = true
[nav]
rate_hz = 100
attitude_sigma_deg = 0.5
attitude_bias_deg = [0.1, -0.2, 0.3]
position_sigma_m = 0.02
latency_s = 0.03
[flight]
speed_mps = 4
waypoints = [[0, 0, -2], [10, 0, -2], [10, 10, -3]]
yaw = 45
pitch_deg = 2
roll_deg = -1
sway_deg = 3
sway_period_s = 5
[[object]]
kind = "box"
center = [1, 2]
size = [0.5, 0.01, 0.5]
yaw_deg = 30
base_m = 1.5
[[object]]
kind = "cylinder"
center = [3, 4]
radius_m = 0.2
height_m = 2
[[object]]
kind = "wire"
from = [0, -3, -6]
to = [0, 3, -6]
radius_m = 0.005
[gate]
left = [0, -3]
right = [0, 3]
)",
                                    "full.toml");
  CHECK(s.name == "t");
  CHECK(s.seed == 7);
  CHECK(s.duration_s == 3.0);
  CHECK(s.ground.slope_deg == 5.0);
  CHECK(s.ground.slope_dir_deg == 90.0);
  CHECK(s.ground.roughness_m == 0.05);
  CHECK(s.sensor.rate_hz == 20.0);
  CHECK(s.sensor.first_step == 100);
  CHECK(s.sensor.last_step == 980);
  CHECK(s.sensor.range_sigma_m == 0.02);
  CHECK(s.sensor.max_range_m == 25.0);
  CHECK(s.sensor.min_range_m == 0.1);
  CHECK(s.sensor.dropout == 0.01);
  CHECK(s.sensor.timestamp_at == slant::sim::TimestampAt::kRear);
  CHECK(s.sensor.clock_drift_ppm == 50.0);
  CHECK(s.mount.kappa_deg == 6.0);
  CHECK(s.mount.lever_arm_m == std::array<double, 3>{0.1, 0.0, 0.05});
  CHECK(s.mount.upside_down);
  CHECK(s.nav.rate_hz == 100.0);
  CHECK(s.nav.attitude_sigma_deg == 0.5);
  CHECK(s.nav.attitude_bias_deg == std::array<double, 3>{0.1, -0.2, 0.3});
  CHECK(s.nav.position_sigma_m == 0.02);
  CHECK(s.nav.latency_s == 0.03);
  CHECK(s.flight.speed_mps == 4.0);
  REQUIRE(s.flight.waypoints.size() == 3);
  CHECK(s.flight.waypoints[2] == std::array<double, 3>{10.0, 10.0, -3.0});
  CHECK_FALSE(s.flight.yaw_along_path);
  CHECK(s.flight.yaw_deg == 45.0);
  CHECK(s.flight.pitch_deg == 2.0);
  CHECK(s.flight.roll_deg == -1.0);
  CHECK(s.flight.sway_deg == 3.0);
  CHECK(s.flight.sway_period_s == 5.0);
  REQUIRE(s.objects.size() == 3);
  CHECK(s.objects[0].kind == ObjectKind::kBox);
  CHECK(s.objects[0].center == std::array<double, 2>{1.0, 2.0});
  CHECK(s.objects[0].size == std::array<double, 3>{0.5, 0.01, 0.5});
  CHECK(s.objects[0].yaw_deg == 30.0);
  CHECK(s.objects[0].base_m == 1.5);
  CHECK(s.objects[1].kind == ObjectKind::kCylinder);
  CHECK(s.objects[1].radius_m == 0.2);
  CHECK(s.objects[1].height_m == 2.0);
  CHECK(s.objects[2].kind == ObjectKind::kWire);
  CHECK(s.objects[2].from == std::array<double, 3>{0.0, -3.0, -6.0});
  CHECK(s.objects[2].to == std::array<double, 3>{0.0, 3.0, -6.0});
  CHECK(s.gate.present);
  CHECK(s.gate.right == std::array<double, 2>{0.0, 3.0});
}

TEST_CASE("scenario: an unknown key is an error naming the file, line and key") {
  const std::string msg = error_of("[sensor]\nrate_hz = 40\nrat_hz = 3\n");
  CHECK_THAT(msg, Contains("bad.toml:3:"));
  CHECK_THAT(msg, Contains("sensor.rat_hz"));
  CHECK_THAT(msg, Contains("unknown key"));
  CHECK_THAT(error_of("speed = 3\n"), Contains("speed: unknown key"));
  CHECK_THAT(error_of("[sky]\n"), Contains("sky: unknown key"));
}

TEST_CASE("scenario: a key of another object kind is an error") {
  const std::string msg = error_of("[[object]]\nkind = \"box\"\nradius_m = 0.2\n");
  CHECK_THAT(msg, Contains("object[0].radius_m"));
  CHECK_THAT(msg, Contains("cylinder or wire, not of a box"));
  CHECK_THAT(error_of("[[object]]\nkind = \"box\"\n[[object]]\nkind = \"wire\"\nfrom = [0,0,0]\n"
                      "to = [1,0,0]\nradius_m = 0.01\ncenter = [0, 0]\n"),
             Contains("object[1].center: key of a box or cylinder, not of a wire"));
  CHECK_THAT(error_of("[[object]]\nkind = \"cylinder\"\ncenter = [0, 0]\nheight_m = 2\n"),
             Contains("object[0].radius_m: required for a cylinder"));
  CHECK_THAT(error_of("[[object]]\nkind = \"pyramid\"\n"), Contains("object[0].kind"));
}

TEST_CASE("scenario: impossible values and wrong types are errors naming the key") {
  struct Case {
    const char* toml;
    const char* key;
  };
  const Case cases[] = {
      {"[[object]]\nsize = [0.1, -0.1, 6]\n", "object[0].size"},
      {"[sensor]\nrate_hz = 0\n", "sensor.rate_hz"},
      {"[sensor]\nrate_hz = -40\n", "sensor.rate_hz"},
      {"[sensor]\nfirst_step = 600\nlast_step = 500\n", "sensor.first_step"},
      {"[sensor]\nlast_step = 1081\n", "sensor.last_step"},
      {"[sensor]\nfirst_step = -1\n", "sensor.first_step"},
      {"[sensor]\nfirst_step = 1.5\n", "sensor.first_step"},
      {"[sensor]\ndropout = 1.5\n", "sensor.dropout"},
      {"[sensor]\nmin_range_m = 40\n", "sensor.min_range_m"},
      {"[sensor]\ntimestamp_at = \"middle\"\n", "sensor.timestamp_at"},
      {"[sensor]\nrate_hz = \"fast\"\n", "sensor.rate_hz"},
      {"[sensor]\nrange_sigma_m = nan\n", "sensor.range_sigma_m"},
      {"[flight]\nwaypoints = [[0, 0, -3]]\n", "flight.waypoints"},
      {"[flight]\nwaypoints = [[0, 0, -3], [0, 0]]\n", "flight.waypoints[1]"},
      {"[flight]\nspeed_mps = 0\n", "flight.speed_mps"},
      {"[flight]\nyaw = \"north\"\n", "flight.yaw"},
      {"[flight]\nsway_period_s = 0\n", "flight.sway_period_s"},
      {"[nav]\nrate_hz = 0\n", "nav.rate_hz"},
      {"[nav]\nlatency_s = -0.1\n", "nav.latency_s"},
      {"[nav]\nattitude_bias_deg = [0, 0]\n", "nav.attitude_bias_deg"},
      {"[mount]\nupside_down = 1\n", "mount.upside_down"},
      {"[ground]\nroughness_m = -0.1\n", "ground.roughness_m"},
      {"seed = -1\n", "seed"},
      {"duration_s = -1\n", "duration_s"},
      {"sensor = 3\n", "sensor"},
      {"[[object]]\nkind = \"cylinder\"\ncenter = [0, 0]\nradius_m = -1\nheight_m = 2\n",
       "object[0].radius_m"},
      {"[[object]]\nkind = \"wire\"\nfrom = [0, 0, -1]\nto = [0, 0, -1]\nradius_m = 0.01\n",
       "object[0].to"},
      {"[gate]\nleft = [0, 1]\nright = [0, 1]\n", "gate.right"},
  };
  for (const Case& c : cases) {
    INFO(c.toml);
    const std::string msg = error_of(c.toml);
    CHECK_THAT(msg, Contains(std::string("bad.toml:")));
    CHECK_THAT(msg, Contains(std::string(c.key) + ":"));
  }
  // The place of a range error is the offending line.
  CHECK_THAT(error_of("[sensor]\nfirst_step = 10\n\nrate_hz = -1\n"),
             Contains("bad.toml:4:11: sensor.rate_hz: must be > 0"));
}

TEST_CASE("scenario: unreadable file and TOML syntax errors name the file") {
  try {
    slant::sim::load_scenario("/nonexistent/dir/x.toml");
    FAIL("no error");
  } catch (const ScenarioError& e) {
    CHECK_THAT(std::string(e.what()), Contains("/nonexistent/dir/x.toml"));
    CHECK_THAT(std::string(e.what()), Contains("cannot open"));
  }
  CHECK_THAT(error_of("name = \"a\"\n[sensor\n"), Contains("bad.toml:2:"));
  CHECK_THAT(error_of("name = \"a\"\n[sensor\n"), Contains("TOML syntax"));
}

TEST_CASE("scenario: load_scenario reads a file") {
  const std::string path = std::string(SLANT_BINARY_DIR) + "/test_sim_load.toml";
  {
    std::ofstream f(path);
    f << "name = \"from-file\"\n[sensor]\nrate_hz = 20\n";
  }
  const Scenario s = slant::sim::load_scenario(path);
  CHECK(s.name == "from-file");
  CHECK(s.sensor.rate_hz == 20.0);
  CHECK(s.file == path);
}

// ---------------------------------------------------------------- ray casting

TEST_CASE("ray: straight down from 3 m hits the flat ground at 3.000 m") {
  const World w(Scenario{});
  CHECK(w.cast({0, 0, -3}, {0, 0, 1}, 30.0) == Approx(3.0).margin(1e-12));
  CHECK(w.cast({12.5, -7, -3}, {0, 0, 1}, 30.0) == Approx(3.0).margin(1e-12));
  CHECK(w.cast({0, 0, -3}, {0, 0, -1}, 30.0) == kNoHit);  // up: nothing
  CHECK(w.cast({0, 0, -3}, {1, 0, 0}, 30.0) == kNoHit);   // level: never reaches it
  CHECK(w.cast({0, 0, -40}, {0, 0, 1}, 30.0) == kNoHit);  // beyond range
}

TEST_CASE("ray: centre ray at kappa 12 deg in level flight at 3 m is 3/sin(12 deg) long") {
  Scenario s = quiet_scenario();
  const Simulator sim(s);
  const Eigen::Vector3d d = sim.ray_body(540);
  CHECK(d.x() == Approx(std::cos(12 * kDeg)));
  CHECK(d.y() == Approx(0.0).margin(1e-15));
  CHECK(d.z() == Approx(std::sin(12 * kDeg)));
  CHECK(sim.world().cast({0, 0, -3}, d, 30.0) == Approx(14.4292).epsilon(1e-5));

  // The same through a whole simulated scan, in millimetres.
  run(
      s, [&](const SimScan& scan) { CHECK(scan.range_mm[540] == 14429); },
      [](const SimNav&) {});
}

TEST_CASE("ray: a mirror's steps measure the ground below, the path through the mirror included") {
  Scenario s = quiet_scenario();
  s.mount.mirror_steps = {0, 19};
  s.mount.mirror_range_m = 0.05;
  const Simulator sim(s);
  CHECK((sim.ray_body(9) - Eigen::Vector3d::UnitZ()).norm() < 1e-12);
  CHECK(sim.ray_body(20).z() < 0.0);  // the next step still looks back and up
  // The core's own ray table puts each of those ranges on the ground (d = 0)
  // from the level pose at 3 m: the simulator and the pipeline agree on the mirror.
  slant::Mount mount;
  mount.mirror.first_step = 0;
  mount.mirror.last_step = 19;
  mount.mirror.range_m = 0.05;
  const slant::RayTable rays(mount);
  int scans = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++scans;
        for (int k = 0; k <= 19; ++k) {
          const double range_m = scan.range_mm[static_cast<std::size_t>(k)] * 1e-3;
          CHECK(range_m == Approx(3.057).margin(0.003));
          CHECK((Eigen::Vector3d(0, 0, -3.0) + rays.point_body(k, range_m)).z() == Approx(0.0).margin(0.001));
        }
      },
      [](const SimNav&) {});
  CHECK(scans > 10);
}

TEST_CASE("ray: scan angles and the upside-down mount") {
  Scenario s = quiet_scenario();
  s.mount.kappa_deg = 0.0;
  const Simulator upright(s);
  // step 900: alpha = +90 deg, counter-clockwise seen from above = to the left (-y body).
  CHECK(upright.ray_body(900).y() == Approx(-1.0));
  CHECK(upright.ray_body(180).y() == Approx(1.0));
  CHECK(upright.ray_body(0).x() == Approx(std::cos(135 * kDeg)));
  s.mount.upside_down = true;
  const Simulator flipped(s);
  CHECK(flipped.ray_body(900).y() == Approx(1.0));
  CHECK(flipped.ray_body(540).x() == Approx(1.0));
}

TEST_CASE("ray: boxes, plain and turned") {
  Scenario s;
  slant::sim::ObjectSpec box;
  box.center = {10.0, 0.0};
  box.size = {1.0, 1.0, 2.0};
  s.objects.push_back(box);
  box.center = {10.0, 20.0};
  box.yaw_deg = 45.0;
  s.objects.push_back(box);
  const World w(s);
  CHECK(w.cast({0, 0, -1}, {1, 0, 0}, 30.0) == Approx(9.5));
  CHECK(w.cast({0, 20, -1}, {1, 0, 0}, 30.0) == Approx(10.0 - std::sqrt(0.5)));
  CHECK(w.cast({0, 0, -2.5}, {1, 0, 0}, 30.0) == kNoHit);  // over the top (2 m)
  CHECK(w.cast({10, 0, -5}, {0, 0, 1}, 30.0) == Approx(3.0));  // onto the top
  CHECK(w.cast({0, 0.6, -1}, {1, 0, 0}, 30.0) == kNoHit);  // beside it
}

TEST_CASE("ray: a box with base_m floats above the ground") {
  Scenario s;
  slant::sim::ObjectSpec flag;
  flag.center = {10.0, 0.0};
  flag.size = {0.5, 0.01, 0.5};
  flag.base_m = 1.5;
  s.objects.push_back(flag);
  const World w(s);
  CHECK(w.cast({0, 0, -1.75}, {1, 0, 0}, 30.0) == Approx(9.75));
  CHECK(w.cast({0, 0, -1.4}, {1, 0, 0}, 30.0) == kNoHit);
  CHECK(w.cast({0, 0, -2.1}, {1, 0, 0}, 30.0) == kNoHit);
  CHECK(w.cast({10, 0, -5}, {0, 0, 1}, 30.0) == Approx(3.0));  // top at 2 m
}

TEST_CASE("ray: a vertical cylinder, side and top") {
  Scenario s;
  slant::sim::ObjectSpec c;
  c.kind = ObjectKind::kCylinder;
  c.center = {10.0, 0.0};
  c.radius_m = 0.5;
  c.height_m = 6.0;
  s.objects.push_back(c);
  const World w(s);
  CHECK(w.cast({0, 0, -1}, {1, 0, 0}, 30.0) == Approx(9.5));
  CHECK(w.cast({0, 0.3, -1}, {1, 0, 0}, 30.0) == Approx(10.0 - std::sqrt(0.25 - 0.09)));
  CHECK(w.cast({10, 0.2, -10}, {0, 0, 1}, 30.0) == Approx(4.0));
  CHECK(w.cast({0, 0, -6.5}, {1, 0, 0}, 30.0) == kNoHit);
}

TEST_CASE("ray: a wire, across and end-on") {
  Scenario s;
  slant::sim::ObjectSpec wire;
  wire.kind = ObjectKind::kWire;
  wire.from = {10.0, -5.0, -4.0};
  wire.to = {10.0, 5.0, -4.0};
  wire.radius_m = 0.01;
  s.objects.push_back(wire);
  wire.from = {10.0, 30.0, -4.0};
  wire.to = {20.0, 30.0, -4.0};
  s.objects.push_back(wire);
  const World w(s);
  CHECK(w.cast({0, 0, -4}, {1, 0, 0}, 30.0) == Approx(9.99));
  CHECK(w.cast({0, 0, -4.02}, {1, 0, 0}, 30.0) == kNoHit);
  CHECK(w.cast({0, 6, -4}, {1, 0, 0}, 30.0) == kNoHit);  // past its end
  CHECK(w.cast({0, 30, -4}, {1, 0, 0}, 30.0) == Approx(9.99));  // into the rounded end
  // A slanted ray down onto the wire: from 4 m above it, 45 deg.
  const Eigen::Vector3d down45 = Eigen::Vector3d(1, 0, 1).normalized();
  CHECK(w.cast({6, 0, -8}, down45, 30.0) == Approx(4 * std::sqrt(2.0) - 0.01).epsilon(1e-4));
}

TEST_CASE("ray: the nearest hit wins") {
  Scenario s;
  slant::sim::ObjectSpec near_box, far_box;
  near_box.center = {8.0, 0.0};
  near_box.size = {0.2, 0.2, 3.0};
  far_box.center = {5.0, 0.0};
  far_box.size = {0.2, 0.2, 3.0};
  s.objects = {near_box, far_box};
  const World w(s);
  CHECK(w.cast({0, 0, -1}, {1, 0, 0}, 30.0) == Approx(4.9));
  // And the ground in front of a box: looking down steeply before reaching it.
  const Eigen::Vector3d d = Eigen::Vector3d(1, 0, 1).normalized();
  CHECK(w.cast({0, 0, -1}, d, 30.0) == Approx(std::sqrt(2.0)));
}

TEST_CASE("ray: sloped ground") {
  Scenario s;
  s.ground.slope_deg = 5.0;  // rising toward north
  const World w(s);
  const double rise = std::tan(5 * kDeg);
  CHECK(w.ground().height_m(10, 3) == Approx(10 * rise));
  CHECK(w.cast({10, 0, -3}, {0, 0, 1}, 30.0) == Approx(3.0 - 10 * rise));
  CHECK(w.cast({0, 0, -0.5}, {1, 0, 0}, 30.0) == Approx(0.5 / rise));
  CHECK(w.cast({0, 0, -0.5}, {-1, 0, 0}, 30.0) == kNoHit);  // falls away behind
  s.ground.slope_dir_deg = 90.0;  // rising toward east
  const World east(s);
  CHECK(east.ground().height_m(0, 10) == Approx(10 * rise));
  CHECK(east.ground().height_m(10, 0) == Approx(0.0).margin(1e-12));
  CHECK(east.cast({0, 0, -0.5}, {0, 1, 0}, 30.0) == Approx(0.5 / rise));
}

TEST_CASE("ray: objects stand on sloped ground") {
  Scenario s;
  s.ground.slope_deg = 5.0;
  slant::sim::ObjectSpec pillar;
  pillar.center = {10.0, 0.0};
  pillar.size = {0.1, 0.1, 6.0};
  s.objects.push_back(pillar);
  const World w(s);
  const double ground_m = 10 * std::tan(5 * kDeg);
  CHECK(w.cast({10, 0, -10}, {0, 0, 1}, 30.0) == Approx(10 - ground_m - 6.0));
  CHECK(w.primitives()[0].d_top == Approx(-(ground_m + 6.0)));
  // The bottom reaches the lowest ground under the footprint.
  CHECK(w.primitives()[0].d_bottom >= -(ground_m - 0.05 * std::tan(5 * kDeg)) - 1e-9);
}

TEST_CASE("ray: rough ground is smooth, has the asked std, and rays stop on it") {
  Scenario s;
  s.ground.roughness_m = 0.05;
  s.seed = 11;
  const World w(s);
  const auto& g = w.ground();
  double sum = 0, sum2 = 0, max_step = 0, max_abs = 0;
  int n = 0;
  for (double x = -50; x <= 50; x += 0.5)
    for (double y = -50; y <= 50; y += 0.5) {
      const double h = g.height_m(x, y);
      sum += h;
      sum2 += h * h;
      ++n;
      max_step = std::max(max_step, std::abs(g.height_m(x + 0.05, y) - h));
      max_abs = std::max(max_abs, std::abs(h));
    }
  CHECK(max_abs <= g.roughness_bound_m());
  CHECK(max_abs > 2 * 0.05);
  const double mean = sum / n;
  const double sd = std::sqrt(sum2 / n - mean * mean);
  CHECK(sd == Approx(0.05).epsilon(0.25));
  CHECK(max_step < 0.02);  // smooth: < 2 cm per 5 cm
  // Straight down: the hit is at the field's height.
  CHECK(w.cast({3.3, -1.7, -3}, {0, 0, 1}, 30.0) == Approx(3.0 - g.height_m(3.3, -1.7)));
  // A grazing ray stops on the surface, and no earlier point along it is below ground.
  const Eigen::Vector3d o(0, 0, -3);
  for (int k = 0; k < 20; ++k) {
    const double a = (-60 + 6 * k) * kDeg;
    const Eigen::Vector3d u =
        Eigen::Vector3d(std::cos(a) * std::cos(12 * kDeg), std::sin(a), std::sin(12 * kDeg));
    const double t = w.cast(o, u, 30.0);
    REQUIRE(t != kNoHit);
    const Eigen::Vector3d hit = o + t * u;
    CHECK(w.height_above_ground_m(hit) == Approx(0.0).margin(1e-6));
    double lowest_before = 1e9;
    for (double tt = 0.0; tt < t - 0.01; tt += 0.01)
      lowest_before = std::min(lowest_before, w.height_above_ground_m(o + tt * u));
    CHECK(lowest_before > 0.0);
  }
}

// ---------------------------------------------------------------- flight and truth

TEST_CASE("truth: hag over a slope, flying level and following the terrain") {
  Scenario s = quiet_scenario();
  s.ground.slope_deg = 5.0;
  const double rise = std::tan(5 * kDeg);
  int scans = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++scans;
        CHECK(scan.truth.d == Approx(-3.0));
        CHECK(scan.truth.hag_m == Approx(3.0 - scan.truth.n * rise));
      },
      [](const SimNav&) {});
  CHECK(scans > 0);
  // Waypoints 3 m above the sloped ground: constant height above it.
  s.flight.waypoints = {{-10.0, 0.0, -(3.0 - 10 * rise)}, {10.0, 0.0, -(3.0 + 10 * rise)}};
  run(
      s, [&](const SimScan& scan) { CHECK(scan.truth.hag_m == Approx(3.0).margin(1e-9)); },
      [](const SimNav&) {});
}

TEST_CASE("truth: pose at mid-sweep, yaw along the leg, hover after the last waypoint") {
  Scenario s = quiet_scenario();
  s.flight.waypoints = {{0.0, 0.0, -3.0}, {0.0, 5.0, -3.0}};  // east, 1 s
  s.duration_s = 2.0;
  std::vector<SimScan> scans;
  scans.reserve(100);
  run(s, [&](const SimScan& scan) { scans.push_back(scan); }, [](const SimNav&) {});
  REQUIRE(scans.size() == 80);  // floor((2 - 0.0188) / 0.025) + 1
  // Scan 0: middle of the sweep (step 540) at 540/1440 of 25 ms = 9.375 ms.
  CHECK(scans[0].truth.e == Approx(5.0 * 0.009375));
  CHECK(scans[0].truth.yaw_deg == Approx(90.0));
  CHECK(scans[10].truth.e == Approx(5.0 * (0.25 + 0.009375)));
  CHECK(scans.back().truth.e == Approx(5.0));  // hovering at the end
  CHECK(scans.back().truth.n == Approx(0.0).margin(1e-12));
}

TEST_CASE("truth: sway moves roll and pitch") {
  Scenario s = quiet_scenario();
  s.flight.sway_deg = 4.0;
  s.flight.sway_period_s = 2.0;
  s.flight.pitch_deg = 1.0;
  run(
      s,
      [&](const SimScan& scan) {
        const double t = static_cast<double>(scan.t_step0_ns - Simulator::kFlightStartNs) * 1e-9 +
                         540.0 / 1440.0 * 0.025;
        CHECK(scan.truth.roll_deg == Approx(4.0 * std::sin(kPi * t)).margin(1e-9));
        CHECK(scan.truth.pitch_deg == Approx(1.0 + 4.0 * std::cos(kPi * t)).margin(1e-9));
      },
      [](const SimNav&) {});
}

TEST_CASE("sweep: each step is measured at its own time (motion within the scan)") {
  // Level rays (kappa 0) onto a wide wall 20 m north, flying at it at 5 m/s:
  // step 680 (alpha +35 deg) is measured 280/1440 of a turn after step 400 (-35 deg).
  Scenario s = quiet_scenario();
  s.mount.kappa_deg = 0.0;
  s.flight.waypoints = {{0.0, 0.0, -3.0}, {5.0, 0.0, -3.0}};
  slant::sim::ObjectSpec wall;
  wall.center = {20.0, 0.0};
  wall.size = {0.2, 60.0, 10.0};
  s.objects.push_back(wall);
  int scans = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++scans;
        const double c = std::cos(35 * kDeg);
        const double early_m = scan.range_mm[400] * 1e-3 * c;
        const double late_m = scan.range_mm[680] * 1e-3 * c;
        CHECK(early_m - late_m == Approx(5.0 * 280.0 / 1440.0 * 0.025).margin(0.0015));
        const double t400 = static_cast<double>(scan.t_step0_ns - Simulator::kFlightStartNs) * 1e-9 +
                            400.0 / 1440.0 * 0.025;
        CHECK(early_m == Approx(19.9 - 5.0 * t400).margin(0.0012));
      },
      [](const SimNav&) {});
  CHECK(scans == 40);
}

TEST_CASE("sensor: range codes for no return, beyond max range, too near, dropout") {
  Scenario s = quiet_scenario();
  s.sensor.max_range_m = 10.0;
  slant::sim::ObjectSpec post;  // a post just right of the scanner
  post.center = {0.0, 0.0};
  post.size = {0.01, 0.01, 6.0};
  s.objects.push_back(post);
  // Hovering at 2 m, 1 cm left of the post.
  s.flight.waypoints = {{0.0, -0.01, -2.0}, {0.0, -0.0101, -2.0}};
  s.flight.speed_mps = 0.0001;
  s.flight.yaw_along_path = false;  // nose north
  s.duration_s = 0.1;
  int scans = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++scans;
        CHECK(scan.range_mm[540] == 9619);  // 2 / sin 12 deg: within 10 m
        CHECK(scan.range_mm[420] == 1);     // alpha -30 deg: ground 11.1 m away, beyond 10 m
        CHECK(scan.range_mm[1080] == 1);    // up and behind: nothing
        CHECK(scan.range_mm[180] == 2);     // alpha -90 deg: the post, 5 mm away
        // The truth of what each return came from: codes came from nothing.
        CHECK(scan.hit[540] == World::kHitGround);
        CHECK(scan.hit[420] == World::kHitNothing);
        CHECK(scan.hit[1080] == World::kHitNothing);
        CHECK(scan.hit[180] == World::kHitNothing);
      },
      [](const SimNav&) {});
  CHECK(scans == 4);
  s.objects.clear();
  s.sensor.max_range_m = 30.0;
  s.sensor.dropout = 0.25;
  s.duration_s = 1.0;
  long hits = 0, dropped = 0;
  run(
      s,
      [&](const SimScan& scan) {
        for (std::size_t k = 300; k <= 780; ++k) {
          (scan.range_mm[k] == 1 ? dropped : hits)++;
          CHECK(scan.hit[k] == (scan.range_mm[k] == 1 ? World::kHitNothing : World::kHitGround));
        }
      },
      [](const SimNav&) {});
  CHECK(hits + dropped == 40 * 481);
  CHECK(static_cast<double>(dropped) / static_cast<double>(hits + dropped) ==
        Approx(0.25).margin(0.015));
}

TEST_CASE("sensor: each return names what it came from (object index or ground)") {
  Scenario s = quiet_scenario();
  slant::sim::ObjectSpec bump, post;  // index 0: a low bump off to the side; 1: a post ahead
  bump.center = {20.0, 20.0};
  bump.size = {1.0, 1.0, 0.1};
  post.center = {5.0, 0.0};
  post.size = {0.2, 0.2, 4.0};
  s.objects = {bump, post};
  s.flight.waypoints = {{0.0, 0.0, -2.0}, {0.0, 0.0001, -2.0}};
  s.flight.speed_mps = 0.0001;
  s.flight.yaw_along_path = false;  // nose north, the post straight ahead
  s.duration_s = 0.1;
  int scans = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++scans;
        CHECK(scan.hit[540] == 1);  // the centre ray meets the post's near face, 4.9 m ahead
        CHECK(scan.range_mm[540] == Approx(4900.0 / std::cos(12.0 * kDeg)).margin(2.0));
        CHECK(scan.hit[300] == World::kHitGround);  // 60 deg to the right: the post is not there
      },
      [](const SimNav&) {});
  CHECK(scans == 4);
}

TEST_CASE("sensor: range noise has the asked sigma and is rounded to mm") {
  Scenario s = quiet_scenario();
  s.sensor.range_sigma_m = 0.01;
  double sum = 0, sum2 = 0;
  int n = 0;
  run(
      s,
      [&](const SimScan& scan) {
        const double err = scan.range_mm[540] * 1e-3 - 3.0 / std::sin(12 * kDeg);
        sum += err;
        sum2 += err * err;
        ++n;
      },
      [](const SimNav&) {});
  REQUIRE(n == 80);
  CHECK(sum / n == Approx(0.0).margin(0.004));
  CHECK(std::sqrt(sum2 / n) == Approx(0.01).epsilon(0.25));
}

// ---------------------------------------------------------------- determinism

TEST_CASE("determinism: the same seed gives the same events, another seed differs") {
  auto record = [](const Scenario& s) {
    std::vector<std::uint32_t> ranges;
    std::vector<double> nav;
    run(
        s, [&](const SimScan& scan) { ranges.insert(ranges.end(), scan.range_mm.begin(), scan.range_mm.end()); },
        [&](const SimNav& n) {
          nav.insert(nav.end(), {static_cast<double>(n.t_arrival_ns), n.roll_rad, n.pitch_rad,
                                 n.yaw_rad, n.p_ned.x(), n.p_ned.y(), n.p_ned.z()});
        });
    return std::make_pair(ranges, nav);
  };
  Scenario s = quiet_scenario();
  s.sensor.range_sigma_m = 0.01;
  s.sensor.dropout = 0.01;
  s.ground.roughness_m = 0.03;
  s.nav.attitude_sigma_deg = 0.5;
  s.nav.position_sigma_m = 0.02;
  s.flight.waypoints = {{0.0, 0.0, -3.0}, {2.0, 0.0, -3.0}};
  const auto a = record(s);
  const auto b = record(s);
  CHECK(a.first == b.first);
  CHECK(a.second == b.second);
  s.seed = 2;
  const auto c = record(s);
  REQUIRE(c.first.size() == a.first.size());
  CHECK(c.first != a.first);
  CHECK(c.second != a.second);
}

// ---------------------------------------------------------------- timing

TEST_CASE("timing: 40 Hz scans, last byte (1081/1440) x 25 ms + 1 ms after step 0") {
  Scenario s = quiet_scenario();
  std::vector<std::pair<std::int64_t, std::int64_t>> t;
  run(
      s, [&](const SimScan& scan) { t.emplace_back(scan.t_step0_ns, scan.t_last_byte_ns); },
      [](const SimNav&) {});
  REQUIRE(t.size() == 80);  // 10 m at 5 m/s
  CHECK(t[0].first == Simulator::kFlightStartNs);
  for (std::size_t i = 0; i < t.size(); ++i) {
    CHECK(t[i].second - t[i].first == 18'767'361 + 1'000'000);  // 1081/1440 * 25 ms, rounded
    if (i > 0) CHECK(t[i].first - t[i - 1].first == 25'000'000);
  }
  s.sensor.last_step = 720;
  s.sensor.first_step = 360;
  run(
      s,
      [&](const SimScan& scan) {
        CHECK(scan.t_last_byte_ns - scan.t_step0_ns == 12'517'361 + 1'000'000);
        CHECK(scan.range_mm[100] == 1);  // outside the asked steps
      },
      [](const SimNav&) {});
}

TEST_CASE("timing: sensor clock drift shows in sensor_time_ms, timestamp_at rear is 3 ms earlier") {
  auto stamps = [](const Scenario& s) {
    std::vector<std::pair<std::int64_t, std::uint32_t>> out;
    run(s, [&](const SimScan& scan) { out.emplace_back(scan.t_step0_ns, scan.sensor_time_ms); },
        [](const SimNav&) {});
    return out;
  };
  Scenario s = quiet_scenario();
  const auto ideal = stamps(s);
  REQUIRE(ideal.size() == 80);
  CHECK(ideal[0].second == Simulator::kSensorTimeAtZeroMs + 100);
  CHECK(ideal.back().second - ideal[0].second == 79 * 25);
  s.sensor.clock_drift_ppm = 1000.0;  // exaggerated: 1 ms per second
  const auto fast = stamps(s);
  REQUIRE(fast.size() == 80);
  // The sensor still sees 25 ms per turn on its own clock, so true time per scan is shorter.
  CHECK(fast.back().second - fast[0].second == 79 * 25);
  const double true_ms = static_cast<double>(fast.back().first - fast[0].first) * 1e-6;
  CHECK(true_ms == Approx(79 * 25 / 1.001).margin(1e-3));
  // Against true time, the counter gains 1 ms per second.
  CHECK(fast.back().second - (Simulator::kSensorTimeAtZeroMs + fast.back().first / 1'000'000) == 2);
  s.sensor.clock_drift_ppm = 0.0;
  s.sensor.timestamp_at = slant::sim::TimestampAt::kRear;
  const auto rear = stamps(s);
  for (std::size_t i = 0; i < rear.size(); ++i) {
    CHECK(rear[i].first == ideal[i].first);
    CHECK(ideal[i].second - rear[i].second == 4);  // 3.125 ms earlier, counter floors
  }
}

TEST_CASE("timing: events in arrival order, nav rate and latency") {
  Scenario s = quiet_scenario();
  s.nav.latency_s = 0.05;
  std::int64_t last = 0;
  std::vector<SimNav> navs;
  navs.reserve(1000);
  int scans = 0;
  Simulator sim(s);
  auto scan = std::make_unique<SimScan>();
  SimNav nav{};
  Simulator::Event kind{};
  while (sim.next(kind, *scan, nav)) {
    const std::int64_t t = kind == Simulator::Event::kScan ? scan->t_last_byte_ns : nav.t_arrival_ns;
    CHECK(t >= last);
    last = t;
    if (kind == Simulator::Event::kNav) navs.push_back(nav);
    else ++scans;
  }
  CHECK(scans == sim.scan_count());
  REQUIRE(navs.size() == 101);  // 2 s at 50 Hz, both ends
  CHECK(static_cast<std::int64_t>(navs.size()) == sim.nav_count());
  for (std::size_t i = 0; i < navs.size(); ++i) {
    CHECK(navs[i].time_boot_ms == 100 + 20 * i);
    CHECK(navs[i].t_arrival_ns == static_cast<std::int64_t>(navs[i].time_boot_ms) * 1'000'000 + 50'000'000);
  }
  CHECK(navs[50].p_ned.x() == Approx(-5.0));  // 1 s after the start, noise-free
  CHECK(navs[50].v_ned.x() == Approx(5.0));
  CHECK(navs[50].yaw_rad == Approx(0.0).margin(1e-12));
}

TEST_CASE("nav: attitude noise and bias, position noise") {
  Scenario s = quiet_scenario();
  s.flight.waypoints = {{0.0, 0.0, -3.0}, {100.0, 0.0, -3.0}};  // 20 s, 1001 samples
  s.nav.attitude_sigma_deg = 0.5;
  s.nav.attitude_bias_deg = {1.0, -2.0, 0.0};
  s.nav.position_sigma_m = 0.1;
  double roll_sum = 0, roll_sum2 = 0, pitch_sum = 0, n_sum2 = 0;
  int n = 0;
  Simulator sim(s);
  run(
      s, [](const SimScan&) {},
      [&](const SimNav& nav) {
        const double roll = nav.roll_rad / kDeg;
        roll_sum += roll;
        roll_sum2 += roll * roll;
        pitch_sum += nav.pitch_rad / kDeg;
        const double n_err = nav.p_ned.x() - sim.trajectory().position((nav.time_boot_ms - 100) * 1e-3).x();
        n_sum2 += n_err * n_err;
        ++n;
      });
  REQUIRE(n == 1001);
  const double roll_mean = roll_sum / n;
  CHECK(roll_mean == Approx(1.0).margin(0.05));
  CHECK(std::sqrt(roll_sum2 / n - roll_mean * roll_mean) == Approx(0.5).epsilon(0.1));
  CHECK(pitch_sum / n == Approx(-2.0).margin(0.05));
  CHECK(std::sqrt(n_sum2 / n) == Approx(0.1).epsilon(0.1));
}

TEST_CASE("sim: no heap allocation per event once warm") {
  Scenario s = quiet_scenario();
  s.ground.roughness_m = 0.02;
  s.sensor.dropout = 0.01;
  slant::sim::ObjectSpec pillar;
  pillar.center = {5.0, -3.0};
  s.objects.push_back(pillar);
  Simulator sim(s);
  auto scan = std::make_unique<SimScan>();
  SimNav nav{};
  Simulator::Event kind{};
  for (int i = 0; i < 10; ++i) REQUIRE(sim.next(kind, *scan, nav));
  const std::size_t before = g_allocations.load();
  int events = 0;
  while (sim.next(kind, *scan, nav)) ++events;
  const std::size_t after = g_allocations.load();
  CHECK(events > 150);
  CHECK(after - before == 0);
}

TEST_CASE("scenarios/: every file loads, has both pillars and the gate truth, flies <= 15 s") {
  for (const char* name :
       {"imav2010", "imav2010-clutter", "kappa6-2m", "slope", "slope-down"}) {
    INFO(name);
    const slant::sim::Scenario s = slant::sim::load_scenario(std::string(SLANT_SOURCE_DIR) + "/scenarios/" + name + ".toml");
    REQUIRE(s.gate.present);
    int pillars = 0;
    for (const auto& o : s.objects)
      if (o.kind == slant::sim::ObjectKind::kBox && o.size[2] >= 5.9 &&
          ((o.center == s.gate.left) || (o.center == s.gate.right)))
        ++pillars;
    CHECK(pillars == 2);
    const slant::sim::Simulator sim(s);
    CHECK(sim.end_ns() - slant::sim::Simulator::kFlightStartNs <= 15'000'000'000LL);
  }
}

TEST_CASE("scenarios/: the slope flights keep 3 m above the sloped ground") {
  for (const char* name : {"slope", "slope-down"}) {
    INFO(name);
    const Scenario s = slant::sim::load_scenario(std::string(SLANT_SOURCE_DIR) + "/scenarios/" +
                                                 name + ".toml");
    CHECK(s.ground.slope_deg == 5.0);
    double worst = 0.0, lowest_d = 0.0, highest_d = -100.0;
    int scans = 0;
    run(
        s,
        [&](const SimScan& scan) {
          ++scans;
          worst = std::max(worst, std::abs(scan.truth.hag_m - 3.0));
          lowest_d = std::min(lowest_d, scan.truth.d);
          highest_d = std::max(highest_d, scan.truth.d);
        },
        [](const SimNav&) {});
    CHECK(scans > 400);
    CHECK(worst < 1e-3);
    CHECK(highest_d - lowest_d > 5.0);  // it climbs (or descends) with the ground
  }
}

TEST_CASE("ray: cast reports what it hit") {
  Scenario s;
  slant::sim::ObjectSpec box;
  box.center = {10.0, 0.0};
  box.size = {1.0, 1.0, 2.0};
  s.objects.push_back(box);
  const World w(s);
  int hit = 99;
  w.cast({0, 0, -1}, {1, 0, 0}, 30.0, &hit);
  CHECK(hit == 0);
  w.cast({0, 0, -3}, {0, 0, 1}, 30.0, &hit);
  CHECK(hit == World::kHitGround);
  w.cast({0, 0, -3}, {0, 0, -1}, 30.0, &hit);
  CHECK(hit == World::kHitNothing);
}

TEST_CASE("scenarios/: the clutter scene's traps are seen as intended") {
  const Scenario s =
      slant::sim::load_scenario(std::string(SLANT_SOURCE_DIR) + "/scenarios/imav2010-clutter.toml");
  Simulator sim(s);
  auto scan = std::make_unique<SimScan>();
  SimNav nav{};
  Simulator::Event kind{};
  while (sim.next(kind, *scan, nav)) {
  }
  const auto& hits = sim.object_hits();
  REQUIRE(hits.size() == s.objects.size());
  int short_poles = 0, tall_poles = 0, flags = 0;
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const auto& o = s.objects[i];
    INFO("object " << i);
    if (o.kind != ObjectKind::kBox) continue;
    if (o.size[2] >= 5.9) {  // pillars and decoys: far above the hit threshold of 20
      ++tall_poles;
      CHECK(hits[i] > 200);
    } else if (o.size[0] < 0.1 && o.size[2] <= 0.3) {  // the low-hit pair
      ++short_poles;
      CHECK(hits[i] > 0);
      CHECK(hits[i] < 20);
    } else if (o.base_m > 0.0) {  // flags: all swept by the scanner
      ++flags;
      CHECK(hits[i] > 50);
    }
  }
  CHECK(tall_poles == 4);
  CHECK(short_poles == 2);
  CHECK(flags == 6);
}

TEST_CASE("ray: a platform and a ditch are ground, with flat surfaces and vertical sides") {
  Scenario s;
  slant::sim::PlatformSpec platform;
  platform.center = {10.0, 0.0};
  platform.size = {4.0, 6.0};
  platform.height_m = 0.5;
  slant::sim::PlatformSpec ditch;
  ditch.center = {-10.0, 0.0};
  ditch.size = {2.0, 6.0};
  ditch.height_m = -0.6;
  s.ground.platforms = {platform, ditch};
  const World w(s);
  CHECK(w.ground().height_m(10.0, 2.9) == Approx(0.5));
  CHECK(w.ground().height_m(12.1, 0.0) == Approx(0.0));
  CHECK(w.ground().height_m(-10.0, 0.0) == Approx(-0.6));
  CHECK(w.height_above_ground_m({-10.5, 1.0, -3.0}) == Approx(3.6));
  int hit = 0;
  // Down onto the top, and against the side (8 m north of the platform's near edge at n = 8).
  CHECK(w.cast({10.0, 0.0, -3.0}, {0, 0, 1}, 30.0, &hit) == Approx(2.5));
  CHECK(hit == World::kHitGround);
  CHECK(w.cast({0.0, 0.0, -0.25}, {1, 0, 0}, 30.0) == Approx(8.0));
  // Into the ditch: the floor; a flat ray over it meets the far wall (n = -11) below the rim.
  CHECK(w.cast({-10.0, 0.0, -3.0}, {0, 0, 1}, 30.0) == Approx(3.6));
  const Eigen::Vector3d u = Eigen::Vector3d(-1.0, 0.0, 0.2).normalized();  // 0.2 m down per m
  const double t = w.cast({-8.0, 0.0, -0.4}, u, 30.0, &hit);  // crosses the rim at n = -10, 1 m past the wall
  CHECK(hit == World::kHitGround);
  CHECK(t * u.x() == Approx(-3.0));  // the far wall
  CHECK(-0.4 + t * u.z() == Approx(0.2));  // 0.2 m below the rim, above the floor
  // Flat ground beyond the patches is untouched, and lowest_height_m knows the ditch.
  CHECK(w.cast({30.0, 0.0, -3.0}, {0, 0, 1}, 30.0) == Approx(3.0));
  CHECK(w.ground().lowest_height_m(-10.0, 0.0, 1.0) <= -0.6);
}

TEST_CASE("scenario: ground platforms are read and checked") {
  const Scenario s = parse_scenario(
      "[[ground.platform]]\ncenter = [1.0, 2.0]\nsize = [3.0, 4.0]\nyaw_deg = 10.0\nheight_m = -0.5\n"
      "[[ground.platform]]\ncenter = [20.0, 0.0]\n",
      "p.toml");
  REQUIRE(s.ground.platforms.size() == 2);
  CHECK(s.ground.platforms[0].size[1] == 4.0);
  CHECK(s.ground.platforms[0].yaw_deg == 10.0);
  CHECK(s.ground.platforms[0].height_m == -0.5);
  CHECK(s.ground.platforms[1].height_m == 0.3);  // the default
  CHECK_THAT(error_of("[[ground.platform]]\nheight = 1.0\n"), Contains("ground.platform[0].height"));
  CHECK_THAT(error_of("[[ground.platform]]\nheight_m = 0.0\n"), Contains("ground.platform[0].height_m"));
  CHECK_THAT(error_of("[[ground.platform]]\nsize = [0.0, 1.0]\n"), Contains("ground.platform[0].size"));
}

TEST_CASE("truth: a hold at the first waypoint, then the legs, the hover turns at the hover yaw rate") {
  Scenario s = quiet_scenario();
  s.flight.waypoints = {{0.0, 0.0, -0.25}, {0.0, 0.0, -3.0}, {5.0, 0.0, -3.0}};
  s.flight.speed_mps = 1.0;
  s.flight.start_hold_s = 2.0;
  s.flight.hover_yaw_rate_dps = 10.0;
  s.duration_s = 12.75;  // 2 s hold + 2.75 s climb + 5 s north + 3 s hover
  std::vector<slant::sim::TruthPose> truth;
  run(s, [&](const SimScan& scan) { truth.push_back(scan.truth); }, [](const SimNav&) {});
  REQUIRE(truth.size() > 500);
  CHECK(truth[40].d == Approx(-0.25));  // 1.0 s: still on the ground
  CHECK(truth[40].hag_m == Approx(0.25));
  CHECK(truth[40].yaw_deg == Approx(0.0).margin(1e-9));  // heading of the leg after the climb
  CHECK(truth[120].d == Approx(-0.25 - (3.0 + 0.009375 - 2.0)));  // climbing at 1 m/s
  CHECK(truth[280].n == Approx(7.009375 - 4.75));
  const slant::sim::TruthPose& last = truth.back();
  CHECK(last.n == Approx(5.0));
  const double t_last = static_cast<double>(truth.size() - 1) * 0.025 + 0.009375;
  CHECK(last.yaw_deg == Approx(10.0 * (std::min(t_last, 12.75) - 9.75)).margin(0.3));
}

// ---------------------------------------------------------------- effects of a real sensor and airframe

namespace {

// Hovering at 3 m, nose north, for `seconds` (40 scans a second).
Scenario hover_scenario(double seconds) {
  Scenario s = quiet_scenario();
  s.flight.waypoints = {{0.0, 0.0, -3.0}, {0.0, 0.0001, -3.0}};
  s.flight.speed_mps = 0.0001;
  s.flight.yaw_along_path = false;
  s.duration_s = seconds;
  return s;
}

}  // namespace

TEST_CASE("scenario: the keys of the real sensor's effects are read, default off and checked") {
  const Scenario d = parse_scenario("", "empty.toml");
  CHECK(d.sensor.mixed_pixel_prob == 0.0);
  CHECK(d.sensor.beam_width_deg == 0.25);
  CHECK(d.sensor.detection_threshold == 0.0);
  CHECK(d.sensor.spurious_rate == 0.0);
  CHECK(d.sensor.spurious_max_range_m == 2.0);
  CHECK(d.sensor.error_code_rate == 0.0);
  CHECK(d.sensor.usb_jitter_ms == 0.0);
  CHECK(d.ground.reflectivity == 0.3);
  CHECK(d.ground.grass_height_m == 0.0);
  CHECK(d.ground.grass_density_per_m == 20.0);
  CHECK(d.mount.vibration_deg == 0.0);
  CHECK(d.mount.vibration_hz == 23.0);
  CHECK(d.nav.attitude_latency_s == 0.0);
  CHECK(d.nav.time_jitter_ms == 0.0);
  const Scenario s = parse_scenario(
      "[sensor]\nmixed_pixel_prob = 0.5\nbeam_width_deg = 0.3\ndetection_threshold = 0.01\n"
      "spurious_rate = 0.002\nspurious_max_range_m = 3.0\nerror_code_rate = 0.001\nusb_jitter_ms = 1.5\n"
      "[ground]\nreflectivity = 0.2\ngrass_height_m = 0.05\ngrass_density_per_m = 30.0\n"
      "[mount]\nvibration_deg = 0.3\nvibration_hz = 25.0\n"
      "[nav]\nattitude_latency_s = 0.02\ntime_jitter_ms = 1.0\n"
      "[[object]]\nkind = \"wire\"\nfrom = [0.0, 0.0, -1.0]\nto = [1.0, 0.0, -1.0]\nradius_m = 0.01\nreflectivity = 0.1\n",
      "all.toml");
  CHECK(s.sensor.mixed_pixel_prob == 0.5);
  CHECK(s.sensor.beam_width_deg == 0.3);
  CHECK(s.sensor.detection_threshold == 0.01);
  CHECK(s.sensor.spurious_rate == 0.002);
  CHECK(s.sensor.spurious_max_range_m == 3.0);
  CHECK(s.sensor.error_code_rate == 0.001);
  CHECK(s.sensor.usb_jitter_ms == 1.5);
  CHECK(s.ground.reflectivity == 0.2);
  CHECK(s.ground.grass_height_m == 0.05);
  CHECK(s.ground.grass_density_per_m == 30.0);
  CHECK(s.mount.vibration_deg == 0.3);
  CHECK(s.mount.vibration_hz == 25.0);
  CHECK(s.nav.attitude_latency_s == 0.02);
  CHECK(s.nav.time_jitter_ms == 1.0);
  CHECK(s.objects.at(0).reflectivity == 0.1);
  CHECK_THAT(error_of("[sensor]\nmixed_pixel_prob = 1.5\n"), Contains("sensor.mixed_pixel_prob"));
  CHECK_THAT(error_of("[ground]\ngrass_height_m = -0.1\n"), Contains("ground.grass_height_m"));
  CHECK_THAT(error_of("[[object]]\nreflectivity = 2.0\n"), Contains("object[0].reflectivity"));
  CHECK_THAT(error_of("[mount]\nvibration = 0.3\n"), Contains("unknown key"));
}

TEST_CASE("effects: mixed pixels at a pillar's edges lie between the pillar and the ground behind") {
  Scenario s = hover_scenario(2.0);
  s.sensor.mixed_pixel_prob = 1.0;
  slant::sim::ObjectSpec pillar;  // 0.3 m wide, 8 m ahead: the ground behind is 14.4 m away
  pillar.center = {8.0, 0.0};
  pillar.size = {0.3, 0.3, 6.0};
  s.objects.push_back(pillar);
  int scans = 0, mixed = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++scans;
        for (std::size_t k = 500; k <= 580; ++k) {
          if (scan.hit[k] != World::kHitMixed) continue;
          ++mixed;
          CHECK(scan.range_mm[k] > 7850 + 200);   // the pillar face at 7.85 / cos(12 deg) ~ 8.0 m
          CHECK(scan.range_mm[k] < 14430 - 200);  // the ground, 3 / sin(12 deg)
          // Beside a pillar return on one side and a ground return on the other.
          const bool pillar_near = scan.hit[k - 1] == 0 || scan.hit[k + 1] == 0;
          const bool ground_near = scan.hit[k - 1] == World::kHitGround || scan.hit[k + 1] == World::kHitGround;
          CHECK(pillar_near);
          CHECK(ground_near);
        }
        // Off the edges nothing is mixed.
        for (std::size_t k = 300; k < 500; ++k) CHECK(scan.hit[k] == World::kHitGround);
      },
      [](const SimNav&) {});
  // Two edges a scan: at most two mixed pixels, about one in 0.8 of the beams
  // across an edge is far enough from both surfaces to count (the draw in 0.1..0.9).
  CHECK(mixed <= 2 * scans);
  CHECK(mixed >= scans);
  Scenario half = s;
  half.sensor.mixed_pixel_prob = 0.5;
  int mixed_half = 0;
  run(
      half,
      [&](const SimScan& scan) {
        for (std::size_t k = 500; k <= 580; ++k) mixed_half += scan.hit[k] == World::kHitMixed;
      },
      [](const SimNav&) {});
  CHECK(static_cast<double>(mixed_half) / mixed == Approx(0.5).margin(0.12));
}

TEST_CASE("effects: the return probability follows range, incidence and reflectivity, intensities too") {
  Scenario s = hover_scenario(20.0);  // 800 scans
  s.sensor.detection_threshold = 0.02;
  // The front ray meets flat ground 3 / sin 12 = 14.43 m ahead at 12 deg:
  // signal 0.3 x sin 12 x (10 / 14.43)^2 = 0.0300, p = 1 - exp(-0.0300 / 0.02).
  const double sig_front = 0.3 * std::sin(12.0 * kDeg) * std::pow(10.0 / (3.0 / std::sin(12.0 * kDeg)), 2.0);
  // 50 deg to the side the ground is farther (22.4 m), the incidence as grazing.
  const double a = 50.0 * kDeg;
  const double r_side = 3.0 / (std::sin(12.0 * kDeg) * std::cos(a));
  const double sig_side = 0.3 * (3.0 / r_side) * std::pow(10.0 / r_side, 2.0);
  slant::sim::ObjectSpec white, dark;  // two walls face-on 10 m to the left, one dark
  white.center = {5.0, -12.0};
  white.size = {4.0, 0.2, 6.0};
  white.reflectivity = 0.8;
  dark = white;
  dark.center = {-5.0, -12.0};
  dark.reflectivity = 0.05;
  s.objects = {white, dark};
  int front = 0, side = 0, n = 0;
  long intensity_sum = 0;
  int white_hits = 0, dark_hits = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++n;
        if (scan.range_mm[540] > 5) {
          ++front;
          intensity_sum += scan.intensity[540];
        }
        side += scan.range_mm[540 - 200] > 5;  // 50 deg to the right: ground only
        for (std::size_t k = 0; k < 1081; ++k) {
          white_hits += scan.hit[k] == 0;
          dark_hits += scan.hit[k] == 1;
        }
      },
      [](const SimNav&) {});
  CHECK(static_cast<double>(front) / n == Approx(1.0 - std::exp(-sig_front / 0.02)).margin(0.04));
  CHECK(static_cast<double>(side) / n == Approx(1.0 - std::exp(-sig_side / 0.02)).margin(0.04));
  CHECK(side < front);
  CHECK(static_cast<double>(intensity_sum) / front == Approx(4000.0 * sig_front).margin(1.0));
  // The same wall, dark, returns less often.
  CHECK(dark_hits < 0.8 * white_hits);
  CHECK(white_hits > 0);
}

TEST_CASE("effects: spurious short returns and error codes at the asked rates, labelled") {
  Scenario s = hover_scenario(5.0);
  s.sensor.spurious_rate = 0.01;
  s.sensor.spurious_max_range_m = 2.0;
  s.sensor.error_code_rate = 0.005;
  long steps = 0, spurious = 0, codes = 0;
  run(
      s,
      [&](const SimScan& scan) {
        for (std::size_t k = 0; k < 1081; ++k) {
          ++steps;
          if (scan.hit[k] == World::kHitSpurious) {
            ++spurious;
            CHECK(scan.range_mm[k] >= 100);
            CHECK(scan.range_mm[k] <= 2000);
          }
          codes += scan.range_mm[k] == 3;
        }
      },
      [](const SimNav&) {});
  // Spurious steps later hit by an error code lose their label: 0.01 x 0.995.
  CHECK(static_cast<double>(spurious) / static_cast<double>(steps) == Approx(0.01 * 0.995).margin(0.001));
  CHECK(static_cast<double>(codes) / static_cast<double>(steps) == Approx(0.005).margin(0.0007));
}

TEST_CASE("effects: grass stops the beam in the canopy as often as its density says") {
  Scenario s = hover_scenario(10.0);
  s.ground.grass_height_m = 0.10;
  s.ground.grass_density_per_m = 5.0;
  // Front ray: 12 deg onto the ground, 0.481 m of path in the grass; the
  // return's height above the soil is h - min(depth, path) sin 12.
  const double sine = std::sin(12.0 * kDeg);
  const double path = 0.10 / sine;
  const double mean_depth = (1.0 - std::exp(-5.0 * path)) / 5.0;
  const double soil_mm = 3000.0 / sine;
  double sum_h = 0.0;
  int n = 0, soil = 0;
  run(
      s,
      [&](const SimScan& scan) {
        const double h = 3.0 - scan.range_mm[540] * 1e-3 * sine;  // above the soil
        CHECK(h >= -0.001);
        CHECK(h <= 0.10 + 0.001);
        CHECK(scan.hit[540] == World::kHitGround);
        sum_h += h;
        soil += std::abs(scan.range_mm[540] - soil_mm) < 1.0;
        ++n;
      },
      [](const SimNav&) {});
  CHECK(sum_h / n == Approx(0.10 - mean_depth * sine).margin(0.004));
  CHECK(static_cast<double>(soil) / n == Approx(std::exp(-5.0 * path)).margin(0.04));
}

TEST_CASE("effects: the scanner vibrates at the asked amplitude and frequency, the navigation does not see it") {
  Scenario s = hover_scenario(2.0);
  s.mount.vibration_deg = 0.3;
  s.mount.vibration_hz = 23.0;
  Simulator sim(s);
  double max_roll = 0.0, max_pitch = 0.0;
  int crossings = 0;
  double last = 0.0;
  for (int i = 0; i <= 10000; ++i) {  // 1 s at 10 kHz
    double r, p;
    sim.scanner_vibration(i * 1e-4, r, p);
    max_roll = std::max(max_roll, std::abs(r));
    max_pitch = std::max(max_pitch, std::abs(p));
    if (i > 0 && (r > 0.0) != (last > 0.0)) ++crossings;
    last = r;
  }
  CHECK(max_roll / kDeg == Approx(0.3).epsilon(0.01));
  CHECK(max_pitch / kDeg == Approx(0.3).epsilon(0.01));
  CHECK(crossings == 46);  // two a period
  // The front ray's range swings with the scanner's pitch: 3 / sin(12 +- 0.3 deg).
  std::uint32_t lo = 1u << 30, hi = 0;
  run(
      s,
      [&](const SimScan& scan) {
        lo = std::min(lo, scan.range_mm[540]);
        hi = std::max(hi, scan.range_mm[540]);
      },
      [&](const SimNav& nav) {
        CHECK(nav.roll_rad == 0.0);
        CHECK(nav.pitch_rad == 0.0);
      });
  CHECK(lo >= 3000.0 / std::sin(12.3 * kDeg) - 2.0);
  CHECK(hi <= 3000.0 / std::sin(11.7 * kDeg) + 2.0);
  CHECK(hi - lo > 500);
}

TEST_CASE("effects: late attitude, time stamp jitter of the navigation and USB delay of the scans") {
  Scenario s = quiet_scenario();
  s.flight.waypoints = {{0.0, 0.0, -3.0}, {50.0, 0.0, -3.0}};  // 10 s
  s.flight.sway_deg = 5.0;
  s.flight.sway_period_s = 1.0;
  s.nav.attitude_latency_s = 0.02;
  s.nav.time_jitter_ms = 2.0;
  s.sensor.usb_jitter_ms = 1.5;
  Simulator sim(s);
  Scenario ideal = s;
  ideal.nav.time_jitter_ms = 0.0;
  ideal.nav.attitude_latency_s = 0.0;
  std::vector<SimNav> ideal_navs;
  run(ideal, [](const SimScan&) {}, [&](const SimNav& nav) { ideal_navs.push_back(nav); });
  std::size_t i = 0;
  double sum_dt = 0.0, sum_dt2 = 0.0;
  run(
      s, [](const SimScan&) {},
      [&](const SimNav& nav) {
        REQUIRE(i < ideal_navs.size());
        const SimNav& truth = ideal_navs[i++];
        // The attitude is the one 20 ms before the (true) validity time.
        const double t_valid_s = (truth.time_boot_ms - 100) * 1e-3;
        double r, p, y;
        sim.trajectory().attitude(t_valid_s - 0.02, r, p, y);
        CHECK(nav.roll_rad == Approx(r).margin(1e-12));
        CHECK(nav.pitch_rad == Approx(p).margin(1e-12));
        CHECK(nav.t_arrival_ns == truth.t_arrival_ns);
        const double dt = static_cast<double>(nav.time_boot_ms) - static_cast<double>(truth.time_boot_ms);
        sum_dt += dt;
        sum_dt2 += dt * dt;
      });
  const double n = static_cast<double>(i);
  REQUIRE(n > 400);
  CHECK(sum_dt / n == Approx(0.0).margin(0.3));
  CHECK(std::sqrt(sum_dt2 / n) == Approx(std::sqrt(4.0 + 1.0 / 12.0)).epsilon(0.12));  // + rounding to ms
  // Scans: the extra delay of the last byte is exponential with mean 1.5 ms.
  double sum_delay = 0.0;
  int scans = 0;
  run(
      s,
      [&](const SimScan& scan) {
        const double base_ns = 1081.0 / 1440.0 * 25e6 + 1e6;
        const double delay_ms = (static_cast<double>(scan.t_last_byte_ns - scan.t_step0_ns) - base_ns) * 1e-6;
        CHECK(delay_ms > -0.001);
        sum_delay += delay_ms;
        ++scans;
      },
      [](const SimNav&) {});
  CHECK(sum_delay / scans == Approx(1.5).epsilon(0.2));
}

TEST_CASE("effects: the last echo is the soil under grass and the far side of a mixed pixel") {
  Scenario s = hover_scenario(5.0);
  s.ground.grass_height_m = 0.10;
  s.ground.grass_density_per_m = 5.0;
  const double soil_mm = 3000.0 / std::sin(12.0 * kDeg);
  int canopy = 0, n = 0;
  run(
      s,
      [&](const SimScan& scan) {
        ++n;
        // The front ray: the last echo is always the soil, the first one in the grass or on the soil.
        CHECK(std::abs(scan.last_range_mm[540] - soil_mm) <= 1.0);
        CHECK(scan.last_hit[540] == World::kHitGround);
        CHECK(scan.range_mm[540] <= scan.last_range_mm[540]);
        canopy += scan.range_mm[540] + 1 < scan.last_range_mm[540];
        CHECK(scan.last_range_mm[1080] == 1);  // nothing up and behind
      },
      [](const SimNav&) {});
  CHECK(canopy > n / 2);  // exp(-5 x 0.48) = 9 % reach the soil first
  Scenario edge = hover_scenario(2.0);
  edge.sensor.mixed_pixel_prob = 1.0;
  slant::sim::ObjectSpec pillar;
  pillar.center = {8.0, 0.0};
  pillar.size = {0.3, 0.3, 6.0};
  edge.objects.push_back(pillar);
  int mixed = 0;
  run(
      edge,
      [&](const SimScan& scan) {
        for (std::size_t k = 500; k <= 580; ++k) {
          if (scan.hit[k] == World::kHitMixed) {
            ++mixed;
            CHECK(scan.last_hit[k] == World::kHitGround);
            CHECK(scan.last_range_mm[k] > scan.range_mm[k] + 200);
          } else {
            CHECK(scan.last_range_mm[k] >= scan.range_mm[k]);
          }
          if (scan.hit[k] == 0) CHECK(scan.last_range_mm[k] == scan.range_mm[k]);  // the face itself: one echo
        }
      },
      [](const SimNav&) {});
  CHECK(mixed > 0);
}
