#include <catch2/catch.hpp>

#include <cmath>

#include "slant/geometry.hpp"
#include "slant/mount.hpp"
#include "slant/nav_buffer.hpp"

using namespace slant;

TEST_CASE("centre ray points ahead, pitched down by kappa") {
  Mount m;
  m.kappa_rad = 12.0 * kDegToRad;
  const Eigen::Vector3d d = ray_direction_body(kFrontStep, m);
  CHECK(d.x() == Approx(std::cos(m.kappa_rad)));
  CHECK(d.y() == Approx(0.0).margin(1e-12));
  CHECK(d.z() == Approx(std::sin(m.kappa_rad)));
}

TEST_CASE("ray directions follow design.md for upright and upside-down mounts") {
  Mount m;
  m.kappa_rad = 6.0 * kDegToRad;
  for (int step : {0, 100, 540, 700, 900, 1080}) {
    const double a = scan_angle_rad(step);
    const Eigen::Vector3d up = ray_direction_body(step, m);
    CHECK(up.x() == Approx(std::cos(a) * std::cos(m.kappa_rad)).margin(1e-12));
    CHECK(up.y() == Approx(-std::sin(a)).margin(1e-12));
    CHECK(up.z() == Approx(std::cos(a) * std::sin(m.kappa_rad)).margin(1e-12));
    Mount flipped = m;
    flipped.upside_down = true;
    const Eigen::Vector3d dn = ray_direction_body(step, flipped);
    CHECK(dn.x() == Approx(up.x()).margin(1e-12));
    CHECK(dn.y() == Approx(-up.y()).margin(1e-12));
    CHECK(dn.z() == Approx(up.z()).margin(1e-12));
  }
  // Step 900 is 90 deg counter-clockwise: to the left (-y in FRD).
  const Eigen::Vector3d left = ray_direction_body(900, m);
  CHECK(left.y() == Approx(-1.0));
}

TEST_CASE("laser to body is a proper rigid transform carrying the lever arm") {
  Mount m;
  m.kappa_rad = 12.0 * kDegToRad;
  m.lever_arm_body = Eigen::Vector3d(0.1, -0.02, 0.15);
  const Eigen::Isometry3d t = laser_to_body(m);
  CHECK((t.linear() * t.linear().transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-12);
  CHECK(t.linear().determinant() == Approx(1.0));
  // The laser origin maps to the lever arm; a point 2 m along the centre ray
  // lands 2 m along the pitched-down direction from it.
  CHECK((t * Eigen::Vector3d::Zero() - m.lever_arm_body).norm() < 1e-12);
  const Eigen::Vector3d p = t * Eigen::Vector3d(0, 0, 2.0);
  CHECK((p - (m.lever_arm_body + 2.0 * ray_direction_body(kFrontStep, m))).norm() < 1e-12);
}

TEST_CASE("mount roll turns the scan line about the centre ray") {
  Mount m;
  m.kappa_rad = 12.0 * kDegToRad;
  m.roll_rad = 2.0 * kDegToRad;
  const Eigen::Vector3d centre = ray_direction_body(kFrontStep, m);
  CHECK(centre.x() == Approx(std::cos(m.kappa_rad)));
  CHECK(centre.z() == Approx(std::sin(m.kappa_rad)));
  // A lateral ray (90 deg right) is no longer in the x_b-y_b plane: a positive
  // roll (about +z_l) turns it down toward y_l by the roll angle.
  const Eigen::Vector3d right = ray_direction_body(kFrontStep - 360, m);
  CHECK(std::asin(right.dot(Eigen::Vector3d(-std::sin(m.kappa_rad), 0, std::cos(m.kappa_rad)))) ==
        Approx(2.0 * kDegToRad).margin(1e-9));
}

TEST_CASE("a mirror turns its steps' rays to below, by the law of reflection, the path measured through it") {
  Mount m;
  m.kappa_rad = 12.0 * kDegToRad;
  m.lever_arm_body = Eigen::Vector3d(0.1, 0.0, 0.05);
  m.mirror.first_step = 0;
  m.mirror.last_step = 19;
  m.mirror.range_m = 0.05;
  const RayTable plain(Mount{m.kappa_rad, 0.0, m.lever_arm_body, false, Mirror{}});
  const RayTable rays(m);
  CHECK_FALSE(rays.deflected(20));
  CHECK((rays.direction_body(20) - plain.direction_body(20)).norm() < 1e-12);
  CHECK((rays.origin_body(540) - m.lever_arm_body).norm() < 1e-12);
  // The middle step (9) goes straight down from the point 5 cm along its ray.
  REQUIRE(rays.deflected(9));
  CHECK((rays.direction_body(9) - Eigen::Vector3d::UnitZ()).norm() < 1e-12);
  CHECK(rays.inside_m(9) == Approx(0.05));
  CHECK((rays.origin_body(9) - (m.lever_arm_body + 0.05 * plain.direction_body(9))).norm() < 1e-12);
  // A range of 3.05 m through the mirror: the return 3 m below the mirror.
  CHECK((rays.point_body(9, 3.05) - (rays.origin_body(9) + Eigen::Vector3d(0, 0, 3.0))).norm() < 1e-12);
  // Every deflected ray: one plane, angle in = angle out, the fan about 2x the steps' spread.
  const MirrorPlane plane(m.mirror, plain.direction_body(9));
  for (int step : {0, 5, 19}) {
    const Eigen::Vector3d in = plain.direction_body(step), out = rays.direction_body(step);
    CHECK(out.norm() == Approx(1.0));
    CHECK(-in.dot(plane.normal()) == Approx(-out.dot(-plane.normal())).margin(1e-12));
    CHECK((rays.origin_body(step) - m.lever_arm_body - 0.05 * plain.direction_body(9)).dot(plane.normal()) ==
          Approx(0.0).margin(1e-12));
    CHECK(std::acos(out.z()) < 5.0 * kDegToRad);
  }
  // A mirror tilted 2 deg toward the nose sends the middle ray 2 deg forward of straight down.
  m.mirror.tilt_forward_rad = 2.0 * kDegToRad;
  const Eigen::Vector3d forward = RayTable(m).direction_body(9);
  CHECK(std::atan2(forward.x(), forward.z()) == Approx(2.0 * kDegToRad).margin(1e-12));
  CHECK(forward.y() == Approx(0.0).margin(1e-12));
}

TEST_CASE("body to NED applies yaw, pitch and roll in ZYX order") {
  const Eigen::Quaterniond q = quaternion_from_euler(0.0, 0.0, 90.0 * kDegToRad);
  const Eigen::Isometry3d t = body_to_ned(q, Eigen::Vector3d(1, 2, -3));
  const Eigen::Vector3d fwd = t * Eigen::Vector3d::UnitX();
  CHECK(fwd.x() == Approx(1.0));
  CHECK(fwd.y() == Approx(3.0));  // nose east
  CHECK(fwd.z() == Approx(-3.0));
  const Eigen::Quaterniond nose_up = quaternion_from_euler(0.0, 10.0 * kDegToRad, 0.0);
  CHECK((nose_up * Eigen::Vector3d::UnitX()).z() == Approx(-std::sin(10.0 * kDegToRad)));
}

TEST_CASE("self-hit mask drops close returns and configured step intervals") {
  SelfHitMask mask;
  mask.min_range_m = 0.3;
  mask.n_intervals = 1;
  mask.step_intervals[0] = {0, 40};
  CHECK(mask.masks(500, 0.1));
  CHECK_FALSE(mask.masks(500, 2.0));
  CHECK(mask.masks(20, 5.0));
  CHECK_FALSE(mask.masks(41, 5.0));
}

TEST_CASE("mount planning reproduces the paper's kappa and heights") {
  const auto k = kappa_for_max_height(3.1, 30.0);
  REQUIRE(k.has_value());
  CHECK(*k * kRadToDeg == Approx(5.93).margin(0.005));
  CHECK(max_height_for_kappa(12.0 * kDegToRad, 30.0) == Approx(6.24).margin(0.005));
  // A 10 m wide channel needs a little more tilt.
  CHECK(*kappa_for_max_height(3.1, 30.0, 10.0) > *k);
  CHECK_FALSE(kappa_for_max_height(40.0, 30.0).has_value());
  CHECK(ground_line_distance(12.0 * kDegToRad, 3.0) == Approx(14.114).margin(0.001));
  // Round trip.
  CHECK(max_height_for_kappa(*kappa_for_max_height(4.0, 25.0, 6.0), 25.0, 6.0) == Approx(4.0));
}

TEST_CASE("nav buffer interpolates attitude and position and refuses stale data") {
  NavBuffer nav(200'000'000);
  const Eigen::Quaterniond q0 = quaternion_from_euler(0, 0, 0);
  const Eigen::Quaterniond q1 = quaternion_from_euler(0, 0, 20.0 * kDegToRad);
  nav.add(AttitudeSample{0, q0});
  nav.add(AttitudeSample{100'000'000, q1});
  nav.add(PositionSample{0, Eigen::Vector3d(0, 0, -3), Eigen::Vector3d(5, 0, 0)});
  nav.add(PositionSample{100'000'000, Eigen::Vector3d(0.5, 0, -3), Eigen::Vector3d(5, 0, 0)});
  Pose p;
  REQUIRE(nav.pose_at(50'000'000, p) == PoseStatus::kOk);
  CHECK(p.q_ned_body.angularDistance(quaternion_from_euler(0, 0, 10.0 * kDegToRad)) < 1e-9);
  CHECK(p.p_ned.x() == Approx(0.25));
  // An attitude 20 ms older than its stamp: the attitude stamped 70 ms, the position at 50.
  REQUIRE(nav.pose_at(50'000'000, p, 20'000'000) == PoseStatus::kOk);
  CHECK(p.q_ned_body.angularDistance(quaternion_from_euler(0, 0, 14.0 * kDegToRad)) < 1e-9);
  CHECK(p.p_ned.x() == Approx(0.25));
  // Past the newest: extrapolated with the velocity, up to the gap limit.
  REQUIRE(nav.pose_at(150'000'000, p) == PoseStatus::kOk);
  CHECK(p.p_ned.x() == Approx(0.75));
  CHECK(nav.pose_at(400'000'000, p) == PoseStatus::kNoAttitude);
  // Out-of-order samples are refused.
  CHECK_FALSE(nav.add(AttitudeSample{50'000'000, q0}));
  // Ring buffer wraps without losing the newest.
  for (int i = 0; i < 1000; ++i) nav.add(AttitudeSample{200'000'000 + i * 20'000'000LL, q1});
  CHECK(nav.newest_attitude_ns() == 200'000'000 + 999 * 20'000'000LL);
}
