#include <memory>

#include <catch2/catch.hpp>

#include "slant/pipeline.hpp"
#include "synthetic_world.hpp"

using namespace slant;

namespace {
constexpr std::int64_t kScanPeriodNs = 25'000'000;

Pose level_pose(double height_m, double roll_deg = 0, double pitch_deg = 0, double yaw_deg = 0) {
  Pose p;
  p.q_ned_body = quaternion_from_euler(roll_deg * kDegToRad, pitch_deg * kDegToRad, yaw_deg * kDegToRad);
  p.p_ned = Eigen::Vector3d(0, 0, -height_m);
  return p;
}

// The scanner tilted down by kappa, mounted at the body origin.
Mount tilted(double kappa_deg = 12.0) {
  Mount mount;
  mount.kappa_rad = kappa_deg * kDegToRad;
  return mount;
}

std::unique_ptr<Pipeline> pipeline_for(const Mount& mount, HeightMethod method) {
  PipelineConfig config;
  config.mount = mount;
  config.height_method = method;
  return std::make_unique<Pipeline>(config);
}

// The paper's method: a hovering aircraft measures the ground ahead. (The
// terrain method needs to have flown over the ground: see test_pipeline.)
HeightEstimate height_after_scans(const Pose& pose, const Mount& mount, int scans,
                                  const test::World& world = {}) {
  const std::unique_ptr<Pipeline> pipeline = pipeline_for(mount, HeightMethod::kPaper);
  NavBuffer nav;
  test::fill_nav(nav, pose, 0, scans * kScanPeriodNs + kScanPeriodNs);
  HeightEstimate h;
  for (int i = 0; i < scans; ++i) {
    h = pipeline->process(world.scan_from(pose, mount, i * kScanPeriodNs), nav).height;
  }
  return h;
}
}  // namespace

TEST_CASE("flat ground at 3 m with kappa 12 deg gives 3.00 m") {
  const Mount mount = tilted();
  const HeightEstimate h = height_after_scans(level_pose(3.0), mount, 3);
  REQUIRE(h.valid());
  CHECK(h.height_m == Approx(3.0).margin(0.005));
  CHECK(h.rays_used > 300);
}

TEST_CASE("height stays right under roll, pitch and yaw") {
  const Mount mount = tilted();
  struct Attitude { double roll, pitch, yaw; };
  for (const Attitude a : {Attitude{10, 0, 0}, Attitude{0, -8, 0}, Attitude{0, 6, 0},
                           Attitude{0, 0, 135}, Attitude{-7, 5, -60}}) {
    INFO("roll " << a.roll << " pitch " << a.pitch << " yaw " << a.yaw);
    const HeightEstimate h = height_after_scans(level_pose(3.0, a.roll, a.pitch, a.yaw), mount, 3);
    REQUIRE(h.valid());
    CHECK(h.height_m == Approx(3.0).margin(0.005));
  }
}

TEST_CASE("lever arm and upside-down mount: height of the body origin") {
  Mount mount;
  mount.kappa_rad = 6.0 * kDegToRad;
  mount.lever_arm_body = Eigen::Vector3d(0.2, 0.05, 0.3);  // scanner 0.3 m below the body origin
  mount.upside_down = true;
  const HeightEstimate h = height_after_scans(level_pose(2.0, 3, -2, 40), mount, 3);
  REQUIRE(h.valid());
  CHECK(h.height_m == Approx(2.0).margin(0.005));
}

TEST_CASE("the median ignores an obstacle standing in the scan line") {
  const Mount mount = tilted();
  test::World world;
  world.prisms.push_back(test::pillar(14.0, 0.0, 2.0, 1.5));  // a 2 m wide block on the centre rays
  const HeightEstimate h = height_after_scans(level_pose(3.0), mount, 3, world);
  REQUIRE(h.valid());
  CHECK(h.height_m == Approx(3.0).margin(0.01));
}

TEST_CASE("validity goes false with no ground rays and comes back") {
  const Mount mount = tilted();
  const std::unique_ptr<Pipeline> pipeline = pipeline_for(mount, HeightMethod::kPaper);
  test::World world;
  const Pose low = level_pose(3.0);
  const Pose high = level_pose(12.0);  // centre ray meets the ground 57 m ahead: beyond 30 m
  std::int64_t t = 0;
  NavBuffer nav;
  test::fill_nav(nav, low, 0, 10 * kScanPeriodNs);
  for (int i = 1; i <= 5; ++i, t += kScanPeriodNs) {
    REQUIRE(pipeline->process(world.scan_from(low, mount, t), nav).height.valid());
  }
  NavBuffer nav_high;
  test::fill_nav(nav_high, high, t, t + 10 * kScanPeriodNs);
  const HeightEstimate gone = pipeline->process(world.scan_from(high, mount, t), nav_high).height;
  CHECK_FALSE(gone.valid());
  CHECK(gone.status == HeightStatus::kTooHigh);
  t += 10 * kScanPeriodNs;
  NavBuffer nav_back;
  test::fill_nav(nav_back, low, t, t + 10 * kScanPeriodNs);
  const HeightEstimate back = pipeline->process(world.scan_from(low, mount, t), nav_back).height;
  REQUIRE(back.valid());
  CHECK(back.height_m == Approx(3.0).margin(0.005));
}

TEST_CASE("terrain method: hovering where it never flew, a height with the slope's uncertainty") {
  const Mount mount = tilted();
  const std::unique_ptr<Pipeline> pipeline = pipeline_for(mount, HeightMethod::kTerrain);
  test::World world;
  const Pose hover = level_pose(3.0);
  NavBuffer nav;
  test::fill_nav(nav, hover, 0, 50 * kScanPeriodNs);
  HeightEstimate h;
  for (int i = 0; i < 40; ++i) h = pipeline->process(world.scan_from(hover, mount, i * kScanPeriodNs), nav).height;
  // One scan line 14.1 m ahead says nothing about a slope between there and
  // below: the height is the scan's, with the slope prior over 14.1 m (its two
  // parts as likely as before: half level within 1 deg, half within 5 deg,
  // 0.89 m) and the unseen-ground 0.15 m in its sigma.
  REQUIRE(h.valid());
  CHECK(h.source == HeightSource::kScan);
  CHECK(h.height_m == Approx(3.0).margin(0.01));
  const PipelineConfig defaults;
  const SlopePrior slope_prior{defaults.level_prior_share, std::tan(defaults.level_prior_deg * kDegToRad),
                               std::tan(defaults.slope_prior_deg * kDegToRad)};
  const double prior = 3.0 / std::tan(12.0 * kDegToRad) * slope_prior.sigma();
  CHECK(prior == Approx(0.89).margin(0.01));
  CHECK(h.sigma_m == Approx(std::hypot(prior, 0.15)).epsilon(0.05));
}

TEST_CASE("mirror: hovering where it never flew, the ground right below, and a pitch bias hardly moves it") {
  Mount mount = tilted();
  mount.mirror.first_step = 1061;  // 5 deg at the left rear, turned down
  mount.mirror.last_step = 1080;
  mount.mirror.range_m = 0.04;
  test::World world;
  world.ground_d = 0.0;
  // A 0.4 m platform 14 m ahead, under the scan line: the line says 2.6 m, below is 3 m.
  world.prisms.push_back(test::Prism{Eigen::Vector3d(10.0, -5.0, -0.4), Eigen::Vector3d(20.0, 5.0, 0.0)});
  const Pose truth = level_pose(3.0);
  // The navigation's pitch is 0.4 deg off: the scan line's height moves by
  // 3 m / tan 12 deg * tan 0.4 deg = 0.1 m, the mirror's by 3 m * (1 - cos 0.4 deg).
  const Pose biased = level_pose(3.0, 0.0, -0.4);
  const std::unique_ptr<Pipeline> pipeline = pipeline_for(mount, HeightMethod::kTerrain);
  NavBuffer nav;
  test::fill_nav(nav, biased, 0, 50 * kScanPeriodNs);
  HeightEstimate h;
  for (int i = 0; i < 40; ++i) {
    h = pipeline->process(world.scan_from(truth, mount, i * kScanPeriodNs), nav).height;
    REQUIRE(h.valid());
    CHECK(h.source == HeightSource::kMirror);
    CHECK(h.height_m == Approx(3.0).margin(0.002));
  }
  CHECK(h.sigma_m < 0.02);
  // Without the mirror the same scans give the ground ahead's height.
  Mount plain = mount;
  plain.mirror = Mirror{};
  const std::unique_ptr<Pipeline> without = pipeline_for(plain, HeightMethod::kTerrain);
  for (int i = 0; i < 40; ++i) h = without->process(world.scan_from(truth, plain, i * kScanPeriodNs), nav).height;
  REQUIRE(h.valid());
  CHECK(h.source == HeightSource::kScan);
  CHECK(h.height_m < 2.7);
}

TEST_CASE("no navigation and a steep attitude are named as the reason") {
  Mount mount;
  PipelineConfig config;
  config.mount = mount;
  const std::unique_ptr<Pipeline> pipeline = std::make_unique<Pipeline>(config);
  test::World world;
  NavBuffer empty;
  const HeightEstimate no_nav = pipeline->process(world.scan_from(level_pose(3.0), mount, 0), empty).height;
  CHECK(no_nav.status == HeightStatus::kNoNavigation);
  NavBuffer steep_nav;
  const Pose steep = level_pose(3.0, 0, -40, 0);  // nose 40 deg down
  test::fill_nav(steep_nav, steep, 0, 2 * kScanPeriodNs);
  const HeightEstimate steep_h = pipeline->process(world.scan_from(steep, mount, 0), steep_nav).height;
  CHECK(steep_h.status == HeightStatus::kTooSteep);
  CHECK(std::string(to_string(steep_h.status)) == "too steep");
}

TEST_CASE("too few ground rays when most returns are missing") {
  HeightConfig config;
  config.min_ground_rays = 30;
  HeightEstimator est(config);
  est.begin();
  for (int i = 0; i < 10; ++i) est.add_ray(3.0);
  for (int i = 0; i < 5; ++i) est.count_no_return();
  CHECK(est.finish(0).status == HeightStatus::kTooFewGroundRays);
  est.begin();
  for (int i = 0; i < 10; ++i) est.add_ray(3.0);
  for (int i = 0; i < 400; ++i) est.count_no_return();
  CHECK(est.finish(25'000'000).status == HeightStatus::kTooHigh);
}

TEST_CASE("the estimate is the median of the recent scan medians") {
  HeightConfig config;
  config.window = 5;
  config.min_ground_rays = 1;
  HeightEstimator est(config);
  const double medians[] = {3.0, 3.2, 9.0, 3.1, 2.9};
  HeightEstimate e;
  for (int i = 0; i < 5; ++i) {
    est.begin();
    for (int k = 0; k < 11; ++k) est.add_ray(medians[i] + (k - 5) * 0.01);
    e = est.finish(i * kScanPeriodNs);
  }
  CHECK(e.scan_median_m == Approx(2.9));
  CHECK(e.height_m == Approx(3.1));  // median of {3.0, 3.2, 9.0, 3.1, 2.9}: the 9 m glitch is gone
  // After a long gap the history starts again.
  est.begin();
  for (int k = 0; k < 11; ++k) est.add_ray(5.0);
  e = est.finish(10 * 1'000'000'000LL);
  CHECK(e.height_m == Approx(5.0));
}

TEST_CASE("median of an even count averages the middle pair") {
  double v[] = {4.0, 1.0, 3.0, 2.0};
  CHECK(median_in_place(v, 4) == Approx(2.5));
  double w[] = {7.0};
  CHECK(median_in_place(w, 1) == Approx(7.0));
}
