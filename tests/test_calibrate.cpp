// The mount estimator on synthetic flights built here: returns cast from a
// known mount onto a known ground plane, with the navigation's attitude
// errors per scan, range noise and obstacle hits where a test asks for them.
#include <cmath>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "slant/calibrate/mount_estimator.hpp"
#include "slant/nav.hpp"

namespace {

using slant::kDegToRad;
using slant::kRadToDeg;
using slant::Mount;
using slant::calibrate::estimate_mount;
using slant::calibrate::EstimateResult;
using slant::calibrate::EstimatorOptions;
using slant::calibrate::GroundModel;
using slant::calibrate::GroundRay;
using slant::calibrate::Param;
using slant::calibrate::ParamState;

struct Flight {
  Mount mount;                       // the true one
  double ground_d = 0.3;             // plane: d = ground_d + slope_n n + slope_e e
  double slope_n = 0.0, slope_e = 0.0;
  int scans = 600;                   // at 40 Hz
  double sway_deg = 4.0;             // roll = A sin, pitch = A cos (4 s period)
  bool height_steps = true;          // 1.5 .. 5 m, else constant 3 m
  bool turns = false;                // heading turns through 360 deg over the flight (a circle)
  double attitude_sigma_deg = 0.0;   // navigation error, one draw per scan and axis
  double range_sigma_m = 0.0;
  double obstacle_fraction = 0.0;    // returns that hit something standing above the ground
  unsigned seed = 1;
};

double height_at(const Flight& f, double t_s) {
  if (!f.height_steps) return 3.0;
  // 1.5 m, climb to 5 m, hold, descend to 2.5 m, hold (15 s)
  const double phases[] = {1.5, 1.5, 5.0, 5.0, 2.5, 2.5};
  const double u = std::clamp(t_s / 3.0, 0.0, 4.999);
  const int i = static_cast<int>(u);
  return phases[i] + (phases[i + 1] - phases[i]) * (u - i);
}

std::vector<GroundRay> fly(const Flight& f) {
  std::mt19937 rng(f.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const slant::RayTable rays(f.mount);
  const Eigen::Vector3d normal_down(-f.slope_n, -f.slope_e, 1.0);  // p . n = ground_d on it
  std::vector<GroundRay> out;
  for (int k = 0; k < f.scans; ++k) {
    const double t = k / 40.0;
    const double w = 2.0 * slant::kPi * t / 4.0;
    const double roll = f.sway_deg * kDegToRad * std::sin(w);
    const double pitch = f.sway_deg * kDegToRad * std::cos(w);
    const double yaw = f.turns ? 2.0 * slant::kPi * k / f.scans : 0.0;
    // A straight line north at 5 m/s, or a circle of 12 m radius.
    Eigen::Vector3d p(-40.0 + 5.0 * t, 0.0, 0.0);
    if (f.turns) p = Eigen::Vector3d(12.0 * std::sin(yaw), 12.0 * (1.0 - std::cos(yaw)), 0.0);
    p.z() = f.ground_d + f.slope_n * p.x() + f.slope_e * p.y() - height_at(f, t);
    const Eigen::Quaterniond q_true = slant::quaternion_from_euler(roll, pitch, yaw);
    // What the navigation reports: the truth turned by this scan's error.
    const Eigen::Quaterniond q_nav =
        slant::quaternion_from_euler(roll + f.attitude_sigma_deg * kDegToRad * normal(rng),
                                     pitch + f.attitude_sigma_deg * kDegToRad * normal(rng), yaw);
    const Eigen::Matrix3d r = q_true.toRotationMatrix();
    const Eigen::Vector3d origin = p + r * rays.origin_body(0);  // no mirror here
    for (int step = 300; step <= 780; step += 8) {
      const Eigen::Vector3d dir = r * rays.direction_body(step);
      const double denom = dir.dot(normal_down);
      if (denom <= 1e-6) continue;
      double range = (f.ground_d - origin.dot(normal_down)) / denom;
      if (range <= 0.0 || range > 30.0) continue;
      // A hit on something standing 40 % of the way up from the ground.
      if (uniform(rng) < f.obstacle_fraction) range *= 0.6;
      range += f.range_sigma_m * normal(rng);
      out.push_back(GroundRay{k, step, range, q_nav, p});
    }
  }
  return out;
}

Mount wrong_mount(const Mount& truth) {
  Mount m = truth;
  m.kappa_rad = truth.kappa_rad - 1.5 * kDegToRad;
  m.roll_rad = truth.roll_rad + 1.0 * kDegToRad;
  m.lever_arm_body.z() = 0.0;
  return m;
}

double deg_of(const EstimateResult& e, Param p) { return e[p].value * kRadToDeg; }
double sigma_deg(const EstimateResult& e, Param p) { return e[p].sigma * kRadToDeg; }

}  // namespace

TEST_CASE("calibrate: noise-free flight with large tilts and a full turn gives back "
          "every parameter") {
  Flight f;
  f.mount.kappa_rad = 12.0 * kDegToRad;
  f.mount.roll_rad = 0.5 * kDegToRad;
  f.mount.lever_arm_body = Eigen::Vector3d(0.05, 0.0, 0.12);
  f.slope_n = std::tan(1.0 * kDegToRad);   // falls away toward north by 1 deg
  f.slope_e = -std::tan(2.0 * kDegToRad);  // rises toward east by 2 deg
  f.sway_deg = 25.0;
  f.turns = true;
  f.scans = 800;
  const std::vector<GroundRay> rays = fly(f);
  REQUIRE(rays.size() > 10000);
  const EstimateResult e = estimate_mount(rays, wrong_mount(f.mount));
  REQUIRE(e.ok);
  CHECK(e.converged);
  for (int p = 0; p < slant::calibrate::kParamCount; ++p)
    CHECK(e.params[static_cast<std::size_t>(p)].state == ParamState::kEstimated);
  CHECK(deg_of(e, Param::kKappa) == Approx(12.0).margin(1e-5));
  CHECK(deg_of(e, Param::kRoll) == Approx(0.5).margin(1e-5));
  CHECK(e[Param::kLeverZ].value == Approx(0.12).margin(1e-5));
  CHECK(e[Param::kSlopeN].value == Approx(f.slope_n).margin(1e-7));
  CHECK(e[Param::kSlopeE].value == Approx(f.slope_e).margin(1e-7));
  // The plane's height at its reference point.
  CHECK(e[Param::kGroundD].value ==
        Approx(f.ground_d + f.slope_n * e.n_ref + f.slope_e * e.e_ref).margin(1e-5));
  CHECK(e.mount.kappa_rad == Approx(e[Param::kKappa].value));
  CHECK(e.mount.lever_arm_body.x() == 0.05);  // not estimated: as configured
  CHECK(e.rays_used == rays.size());
  CHECK(e.max_tilt_rad * kRadToDeg == Approx(25.0).margin(0.5));
}

TEST_CASE("calibrate: paper-level attitude noise, sway and height steps: kappa and roll "
          "within 4 sigma") {
  Flight f;
  f.mount.kappa_rad = 12.0 * kDegToRad;
  f.attitude_sigma_deg = 0.5;
  f.range_sigma_m = 0.01;
  for (unsigned seed : {1u, 2u, 3u}) {
    f.seed = seed;
    const EstimateResult e = estimate_mount(fly(f), wrong_mount(f.mount));
    REQUIRE(e.ok);
    INFO("seed " << seed << ": kappa " << deg_of(e, Param::kKappa) << " +- "
                 << sigma_deg(e, Param::kKappa) << ", roll " << deg_of(e, Param::kRoll) << " +- "
                 << sigma_deg(e, Param::kRoll));
    CHECK(e.converged);
    REQUIRE(e[Param::kKappa].state == ParamState::kEstimated);
    REQUIRE(e[Param::kRoll].state == ParamState::kEstimated);
    CHECK(std::abs(deg_of(e, Param::kKappa) - 12.0) < 4.0 * sigma_deg(e, Param::kKappa));
    CHECK(std::abs(deg_of(e, Param::kRoll)) < 4.0 * sigma_deg(e, Param::kRoll));
    // The per-scan attitude error is common to ~60 rays: the honest sigma is
    // several times the per-ray one, and of the order of 0.5 deg / sqrt(scans).
    CHECK(sigma_deg(e, Param::kKappa) > 3.0 * e[Param::kKappa].sigma_per_ray * kRadToDeg);
    CHECK(sigma_deg(e, Param::kKappa) > 0.01);
    CHECK(sigma_deg(e, Param::kKappa) < 0.12);
    CHECK(sigma_deg(e, Param::kRoll) > 0.01);
    CHECK(sigma_deg(e, Param::kRoll) < 0.05);
    // 4 deg of sway do not show a vertical lever offset; one heading does not
    // separate the cross slope from the roll: taken as level.
    CHECK(e[Param::kLeverZ].state == ParamState::kNotObservable);
    CHECK(e[Param::kSlopeE].state == ParamState::kAssumedLevel);
    CHECK(e[Param::kSlopeE].entangled_with == Param::kRoll);
    CHECK(std::abs(e[Param::kSlopeE].correlation) > 0.95);
    CHECK(e[Param::kSlopeE].value == 0.0);
    CHECK(e[Param::kSlopeN].state == ParamState::kEstimated);
  }
}

TEST_CASE("calibrate: the uncertainty is honest over many flights "
          "(errors / sigma have rms near 1)") {
  Flight f;
  f.mount.kappa_rad = 12.0 * kDegToRad;
  f.attitude_sigma_deg = 0.5;
  f.range_sigma_m = 0.01;
  f.scans = 400;
  double sum_k = 0.0, sum_r = 0.0;
  const int n = 16;
  for (int seed = 100; seed < 100 + n; ++seed) {
    f.seed = static_cast<unsigned>(seed);
    EstimatorOptions o;
    o.estimate_lever_z = false;
    const EstimateResult e = estimate_mount(fly(f), wrong_mount(f.mount), o);
    REQUIRE(e.ok);
    const double zk = (deg_of(e, Param::kKappa) - 12.0) / sigma_deg(e, Param::kKappa);
    const double zr = deg_of(e, Param::kRoll) / sigma_deg(e, Param::kRoll);
    sum_k += zk * zk;
    sum_r += zr * zr;
  }
  const double rms_k = std::sqrt(sum_k / n), rms_r = std::sqrt(sum_r / n);
  INFO("rms of error/sigma: kappa " << rms_k << ", roll " << rms_r);
  // 16 draws: the rms of a unit normal lies within 0.55 .. 1.45 with > 99 % probability.
  CHECK(rms_k > 0.5);
  CHECK(rms_k < 1.5);
  CHECK(rms_r > 0.5);
  CHECK(rms_r < 1.5);
}

TEST_CASE("calibrate: level flight at one height leaves kappa and the lever arm unobservable") {
  Flight f;
  f.mount.kappa_rad = 12.0 * kDegToRad;
  f.sway_deg = 0.0;
  f.height_steps = false;
  f.attitude_sigma_deg = 0.5;
  f.range_sigma_m = 0.01;
  const EstimateResult e = estimate_mount(fly(f), wrong_mount(f.mount));
  REQUIRE(e.ok);
  CHECK(e.converged);
  CHECK(e[Param::kKappa].state == ParamState::kNotObservable);
  CHECK(e[Param::kKappa].entangled_with == Param::kGroundD);
  CHECK(std::abs(e[Param::kKappa].correlation) > 0.95);
  CHECK(e[Param::kKappa].sigma > 0.25 * kDegToRad);
  CHECK(e[Param::kLeverZ].state == ParamState::kNotObservable);
  CHECK(e[Param::kLeverZ].entangled_with == Param::kGroundD);
  // Kept at the configured values.
  CHECK(e.mount.kappa_rad == wrong_mount(f.mount).kappa_rad);
  CHECK(e.mount.lever_arm_body.z() == 0.0);
  // The roll still shows (across the scan line), over ground taken as level.
  CHECK(e[Param::kRoll].state == ParamState::kEstimated);
  CHECK(std::abs(deg_of(e, Param::kRoll)) < 4.0 * sigma_deg(e, Param::kRoll));
  CHECK(e[Param::kSlopeE].state == ParamState::kAssumedLevel);
  CHECK(e.height_max_m - e.height_min_m < 0.5);
}

TEST_CASE("calibrate: on one straight line a sloped ground model leaves the roll to the "
          "cross slope") {
  Flight f;
  f.mount.kappa_rad = 12.0 * kDegToRad;
  f.attitude_sigma_deg = 0.5;
  f.range_sigma_m = 0.01;
  EstimatorOptions o;
  o.ground = GroundModel::kSloped;
  const Mount wrong = wrong_mount(f.mount);
  const EstimateResult e = estimate_mount(fly(f), wrong, o);
  REQUIRE(e.ok);
  CHECK(e[Param::kRoll].state == ParamState::kNotObservable);
  CHECK(e[Param::kRoll].entangled_with == Param::kSlopeE);
  CHECK(e.mount.roll_rad == wrong.roll_rad);
  // The slope took the 1 deg roll error, times cos(kappa): the roll turns the
  // scan plane about the centre ray, tilted down by kappa.
  CHECK(e[Param::kSlopeE].state == ParamState::kEstimated);
  CHECK(std::atan(e[Param::kSlopeE].value) * kRadToDeg ==
        Approx(std::cos(12.0 * kDegToRad)).margin(0.1));
  CHECK(std::abs(deg_of(e, Param::kKappa) - 12.0) < 4.0 * sigma_deg(e, Param::kKappa));

  SECTION("a level ground model gives the roll back") {
    o.ground = GroundModel::kLevel;
    const EstimateResult l = estimate_mount(fly(f), wrong, o);
    CHECK(l[Param::kSlopeE].state == ParamState::kNotRequested);
    CHECK(l[Param::kSlopeN].state == ParamState::kNotRequested);
    CHECK(l[Param::kRoll].state == ParamState::kEstimated);
    CHECK(std::abs(deg_of(l, Param::kRoll)) < 4.0 * sigma_deg(l, Param::kRoll));
  }
}

TEST_CASE("calibrate: a full turn over sloped ground gives the slopes and the roll together") {
  Flight f;
  f.mount.kappa_rad = 12.0 * kDegToRad;
  f.slope_e = -std::tan(2.0 * kDegToRad);
  f.turns = true;
  f.attitude_sigma_deg = 0.5;
  f.range_sigma_m = 0.01;
  const EstimateResult e = estimate_mount(fly(f), wrong_mount(f.mount));
  REQUIRE(e.ok);
  CHECK(e[Param::kSlopeE].state == ParamState::kEstimated);
  CHECK(e[Param::kSlopeN].state == ParamState::kEstimated);
  CHECK(std::abs(e[Param::kSlopeE].value - f.slope_e) < 4.0 * e[Param::kSlopeE].sigma);
  CHECK(e[Param::kRoll].state == ParamState::kEstimated);
  CHECK(std::abs(deg_of(e, Param::kRoll)) < 4.0 * sigma_deg(e, Param::kRoll));
  CHECK(std::abs(deg_of(e, Param::kKappa) - 12.0) < 4.0 * sigma_deg(e, Param::kKappa));
}

TEST_CASE("calibrate: obstacle hits are set aside, the estimate stands") {
  Flight f;
  f.mount.kappa_rad = 12.0 * kDegToRad;
  f.attitude_sigma_deg = 0.5;
  f.range_sigma_m = 0.01;
  f.obstacle_fraction = 0.05;
  const std::vector<GroundRay> rays = fly(f);
  const EstimateResult e = estimate_mount(rays, wrong_mount(f.mount));
  REQUIRE(e.ok);
  const double off =
      static_cast<double>(rays.size() - e.rays_used) / static_cast<double>(rays.size());
  CHECK(off > 0.03);  // most of the 5 % (the near ones, 40 % up from 1.5 m, are within 5 sigma)
  CHECK(off < 0.07);
  CHECK(std::abs(deg_of(e, Param::kKappa) - 12.0) < 4.0 * sigma_deg(e, Param::kKappa));
  CHECK(std::abs(deg_of(e, Param::kRoll)) < 4.0 * sigma_deg(e, Param::kRoll));
}

TEST_CASE("calibrate: an upside-down scanner with a rolled scan plane") {
  Flight f;
  f.mount.kappa_rad = 8.0 * kDegToRad;
  f.mount.roll_rad = -0.7 * kDegToRad;
  f.mount.upside_down = true;
  f.range_sigma_m = 0.01;
  const EstimateResult e = estimate_mount(fly(f), wrong_mount(f.mount));
  REQUIRE(e.ok);
  CHECK(e.mount.upside_down);
  CHECK(deg_of(e, Param::kKappa) == Approx(8.0).margin(0.01));
  CHECK(deg_of(e, Param::kRoll) == Approx(-0.7).margin(0.01));
}

TEST_CASE("calibrate: too few returns is a result with a reason, not a guess") {
  Flight f;
  f.scans = 5;
  const EstimateResult e = estimate_mount(fly(f), f.mount);
  CHECK_FALSE(e.ok);
  CHECK(e.message.find("too few ground returns") != std::string::npos);
  CHECK(e.message.find("in 5 scans") != std::string::npos);
  const EstimateResult none = estimate_mount({}, f.mount);
  CHECK_FALSE(none.ok);
}
