#include <catch2/catch.hpp>

#include "slant/pipeline.hpp"
#include "synthetic_world.hpp"

using namespace slant;

namespace {
constexpr std::int64_t kScanPeriodNs = 25'000'000;

struct Flight {
  PipelineConfig config;
  test::World world;
  double speed_mps = 5.0;
  double height_m = 3.0;
  double start_n = -30.0;
};

// Flies north along e = 0 at constant height; calls check(result, pose) each scan.
template <typename Check>
void fly(const Flight& f, int scans, Check check) {
  Pipeline pipeline(f.config);
  NavBuffer nav;
  for (int i = 0; i < scans; ++i) {
    const std::int64_t t0 = i * kScanPeriodNs;
    Pose pose;
    pose.p_ned = Eigen::Vector3d(f.start_n + f.speed_mps * static_cast<double>(t0) * 1e-9, 0.0, -f.height_m);
    pose.v_ned = Eigen::Vector3d(f.speed_mps, 0, 0);
    nav.add(AttitudeSample{t0, pose.q_ned_body});
    nav.add(PositionSample{t0, pose.p_ned, pose.v_ned});
    nav.add(AttitudeSample{t0 + 20'000'000, pose.q_ned_body});
    nav.add(PositionSample{t0 + 20'000'000, pose.p_ned + pose.v_ned * 0.02, pose.v_ned});
    const ScanResult& r = pipeline.process(f.world.scan_from(pose, f.config.mount, t0), nav);
    check(r, pose, pipeline);
  }
}
}  // namespace

TEST_CASE("flying at the IMAV gate: height, split, pillars and gate") {
  Flight f;
  f.config.mount.kappa_rad = 12.0 * kDegToRad;
  f.world.prisms.push_back(test::pillar(0.0, -3.0, 0.1, 6.0));
  f.world.prisms.push_back(test::pillar(0.0, 3.0, 0.1, 6.0));
  double first_gate_distance = -1.0;
  double first_confirmed = -1.0;
  double passed_at = 2e9;
  int obstacle_points = 0;
  int misclassified_ground = 0;
  double last_sigma = 10.0;
  fly(f, 260, [&](const ScanResult& r, const Pose& pose, const Pipeline&) {
    // A height once the filter is sure enough: from the ground ahead with the
    // ground's rise, then from the ground below once the aircraft is above it
    // (the scan line starts 14.1 m ahead: 113 scans at 5 m/s).
    // A height in every scan. Until the aircraft is above ground it has seen
    // (the scan line starts 14.1 m ahead: 113 scans at 5 m/s) it is the scan's,
    // carried to below, with a sigma that shrinks as the ground seen grows
    // toward the unseen-ground 0.10 m; then the ground model's, above the
    // floors of a pitch bias (14.1 m x tan 0.05 deg = 0.012 m) and the
    // scanner's range error (0.01 m): noise-free, little more than them.
    REQUIRE(r.height.valid());
    CHECK(r.height.height_m == Approx(3.0).margin(0.01));
    if (r.scan_index < 100) CHECK(r.height.source == HeightSource::kScan);
    if (r.scan_index > 30 && r.scan_index < 100 && r.scan_index % 10 == 0) {
      CHECK(r.height.sigma_m < last_sigma);
      last_sigma = r.height.sigma_m;
    }
    if (r.scan_index > 60 && r.scan_index < 100) CHECK(r.height.sigma_m < 0.19);
    if (r.scan_index > 120) {
      CHECK(r.height.sigma_m >= std::hypot(14.11 * std::tan(0.05 * kDegToRad), 0.01));
      CHECK(r.height.sigma_m < 0.025);
    }
    if (r.scan_index > 120) CHECK(r.height.source == HeightSource::kTerrain);
    for (int i = 0; i < r.n_points; ++i) {
      const ClassifiedPoint& p = r.points[static_cast<std::size_t>(i)];
      if (p.cls == PointClass::kObstacle) {
        ++obstacle_points;
        if (p.p_ned.z() > -0.05) ++misclassified_ground;
      }
    }
    if (r.gate.found && first_gate_distance < 0) first_gate_distance = -pose.p_ned.x();
    if (r.tracked.state == GateState::kConfirmed && first_confirmed < 0) first_confirmed = -pose.p_ned.x();
    if (r.tracked.state == GateState::kPassed && passed_at > 1e9) passed_at = pose.p_ned.x();
  });
  // The tracker confirms the gate soon after the first pillar returns and
  // calls it passed as the aircraft crosses the pillar line.
  CHECK(first_confirmed > 12.5);
  CHECK(first_confirmed < 14.2);
  CHECK(passed_at > 0.0);
  CHECK(passed_at < 0.2);
  CHECK(obstacle_points > 100);
  CHECK(misclassified_ground == 0);
  // The scan line reaches the pillars 14.1 m ahead; 20 hits each take a few metres.
  CHECK(first_gate_distance > 8.0);
  CHECK(first_gate_distance < 14.2);

  // The state at the end.
  Pipeline pipeline(f.config);
  fly(f, 220, [&](const ScanResult& r, const Pose&, const Pipeline& p) {
    if (r.scan_index != 220) return;
    REQUIRE(r.gate.found);
    CHECK(r.gate.width_m == Approx(6.0).margin(0.05));
    CHECK(r.gate.best.left_ned.y() == Approx(-3.0).margin(0.05));
    CHECK(r.gate.best.right_ned.y() == Approx(3.0).margin(0.05));
    CHECK(r.gate.center_ned.x() == Approx(0.0).margin(0.06));
    CHECK(r.gate.passage_ne.x() == Approx(1.0).margin(1e-6));
    int pillars = 0;
    for (int i = 0; i < p.boxes().size(); ++i) {
      const Box& b = p.boxes()[i];
      if (b.hits < 20) continue;
      ++pillars;
      CHECK(b.size().x() < 0.12);
      CHECK(b.size().y() < 0.12);
      CHECK(std::abs(std::abs(b.centroid().y()) - 3.0) < 0.05);
    }
    CHECK(pillars == 2);
  });
}

TEST_CASE("the sweep's motion and deskew place the rays of a moving sweep where they were measured") {
  // With motion inside the sweep, a per-scan pose smears the scan line: a
  // pillar's hits straddle its true place. The position carried on with the
  // velocity (sweep_motion, the default) or a per-step pose (deskew) puts
  // them back.
  enum Mode { kOnePose, kSweepMotion, kDeskew };
  for (Mode mode : {kOnePose, kSweepMotion, kDeskew}) {
    const bool deskew = mode != kOnePose;
    Flight f;
    f.config.deskew = mode == kDeskew;
    f.config.sweep_motion = mode == kSweepMotion;
    f.speed_mps = 10.0;
    f.world.prisms.push_back(test::pillar(0.0, 3.0, 0.1, 6.0));
    double worst = 0.0;
    Pipeline pipeline(f.config);
    NavBuffer nav;
    for (int i = 0; i < 120; ++i) {
      const std::int64_t t0 = i * kScanPeriodNs;
      // Ranges measured from where the aircraft is at each step's own time.
      Scan s;
      s.first_step = 0; s.last_step = kMaxSteps - 1; s.count = kMaxSteps; s.t_step0_ns = t0;
      const RayTable rays(f.config.mount);
      for (int step = 0; step < kMaxSteps; ++step) {
        const double t = static_cast<double>(t0 + step * s.step_period_ns) * 1e-9;
        const Eigen::Vector3d o(f.start_n + f.speed_mps * t, 0, -f.height_m);
        const double range = f.world.cast(o, rays.direction_body(step));
        s.range_mm[static_cast<std::size_t>(step)] =
            range < 30 ? static_cast<std::uint32_t>(std::lround(range * 1000)) : 1u;
      }
      for (std::int64_t t = t0; t < t0 + kScanPeriodNs; t += 5'000'000) {
        const Eigen::Vector3d p(f.start_n + f.speed_mps * static_cast<double>(t) * 1e-9, 0, -f.height_m);
        nav.add(AttitudeSample{t, Eigen::Quaterniond::Identity()});
        nav.add(PositionSample{t, p, Eigen::Vector3d(f.speed_mps, 0, 0)});
      }
      const ScanResult& r = pipeline.process(s, nav);
      for (int k = 0; k < r.n_points; ++k) {
        const ClassifiedPoint& p = r.points[static_cast<std::size_t>(k)];
        if (p.cls == PointClass::kObstacle && p.p_ned.z() < -0.5) worst = std::max(worst, std::abs(p.p_ned.x()));
      }
    }
    INFO("mode " << mode);
    if (deskew) {
      CHECK(worst < 0.06);  // within the pillar's half width + mm rounding
    } else {
      CHECK(worst > 0.06);  // step 180..900 straddle 19 ms: up to ~0.13 m along track at 10 m/s
    }
  }
}

TEST_CASE("processing without navigation gives no points and an invalid height") {
  Pipeline pipeline;
  NavBuffer nav;
  test::World world;
  const ScanResult& r = pipeline.process(world.scan_from(Pose{}, Mount{}, 0), nav);
  CHECK(r.pose_status == PoseStatus::kNoAttitude);
  CHECK(r.n_points == 0);
  CHECK(r.height.status == HeightStatus::kNoNavigation);
  CHECK_FALSE(r.gate.found);
}

TEST_CASE("nav_time_offset_ms: the attitude stamped t + offset and the position as stamped") {
  // Swaying over flat ground (5 deg, 2 s period) with a navigation whose
  // attitude stamped t is the vehicle's at t - 20 ms: the configured offset
  // puts the ground returns back on the ground.
  const auto attitude = [](double t_s) {
    const double phase = 2.0 * kPi * t_s / 2.0;
    return quaternion_from_euler(5.0 * kDegToRad * std::sin(phase), 5.0 * kDegToRad * std::cos(phase), 0.0);
  };
  constexpr std::int64_t kLateNs = 20'000'000;
  for (double offset_ms : {0.0, 20.0}) {
    PipelineConfig config;
    config.nav_time_offset_ms = offset_ms;
    Pipeline pipeline(config);
    NavBuffer nav;
    test::World world;
    double worst = 0.0;
    for (std::int64_t t = 0; t <= 1'500'000'000; t += 10'000'000) {  // 151 samples: all kept
      nav.add(AttitudeSample{t, attitude(static_cast<double>(t - kLateNs) * 1e-9)});
      nav.add(PositionSample{t, Eigen::Vector3d(0, 0, -3), Eigen::Vector3d::Zero()});
    }
    for (int i = 0; i < 40; ++i) {
      const std::int64_t t0 = 200'000'000 + i * kScanPeriodNs;
      const std::int64_t t_mid = t0 + (kMaxSteps - 1) / 2 * Scan{}.step_period_ns;
      Pose truth;
      truth.q_ned_body = attitude(static_cast<double>(t_mid) * 1e-9);
      truth.p_ned = Eigen::Vector3d(0, 0, -3);
      const ScanResult& r = pipeline.process(world.scan_from(truth, config.mount, t0), nav);
      REQUIRE(r.pose_status == PoseStatus::kOk);
      CHECK(r.t_ns == t_mid);
      CHECK(r.pose.p_ned.z() == Approx(-3.0));
      if (offset_ms > 0.0) CHECK(r.pose.q_ned_body.angularDistance(truth.q_ned_body) < 0.01 * kDegToRad);
      for (int k = 0; k < r.n_points; ++k)
        worst = std::max(worst, std::abs(r.points[static_cast<std::size_t>(k)].p_ned.z()));
    }
    INFO("offset " << offset_ms << " ms: worst ground return " << worst << " m off the ground");
    if (offset_ms > 0.0) CHECK(worst < 0.005);
    else CHECK(worst > 0.03);
  }
}
