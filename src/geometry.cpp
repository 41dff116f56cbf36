#include "slant/geometry.hpp"

#include <algorithm>
#include <cmath>

namespace slant {

Eigen::Isometry3d laser_to_body(const Mount& mount) {
  const double ck = std::cos(mount.kappa_rad);
  const double sk = std::sin(mount.kappa_rad);
  Eigen::Matrix3d r_body_laser;
  // Columns: x_l = y_b; y_l = z_l x x_l; z_l = centre ray pitched down by kappa.
  r_body_laser.col(0) = Eigen::Vector3d(0.0, 1.0, 0.0);
  r_body_laser.col(1) = Eigen::Vector3d(-sk, 0.0, ck);
  r_body_laser.col(2) = Eigen::Vector3d(ck, 0.0, sk);
  const double roll = mount.roll_rad + (mount.upside_down ? kPi : 0.0);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = r_body_laser * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.translation() = mount.lever_arm_body;
  return t;
}

Eigen::Vector3d ray_direction_body(int step, const Mount& mount) {
  const double a = scan_angle_rad(step);
  // In the laser frame the ray at scan angle a lies in the x_l-z_l plane.
  const Eigen::Vector3d d_laser(-std::sin(a), 0.0, std::cos(a));
  return laser_to_body(mount).linear() * d_laser;
}

MirrorPlane::MirrorPlane(const Mirror& mirror, const Eigen::Vector3d& middle_ray_body) {
  const Eigen::Vector3d out =
      Eigen::Vector3d(std::tan(mirror.tilt_forward_rad), std::tan(mirror.tilt_right_rad), 1.0).normalized();
  const Eigen::Vector3d u = middle_ray_body.normalized();
  normal_ = (u - out).normalized();  // u - out is 0 only if the mirror turns nothing: not a mirror
  distance_m_ = mirror.range_m * u.dot(normal_);
}

bool MirrorPlane::deflect(const Eigen::Vector3d& u, Eigen::Vector3d& out, double& path_m) const {
  const double facing = u.dot(normal_);
  if (facing <= 1e-6) return false;
  path_m = distance_m_ / facing;
  out = u - 2.0 * facing * normal_;
  return true;
}

RayTable::RayTable(const Mount& mount) : mirror_(mount.mirror) {
  const Eigen::Matrix3d r = laser_to_body(mount).linear();
  for (int step = 0; step < kMaxSteps; ++step) {
    const double a = scan_angle_rad(step);
    d_body_[static_cast<std::size_t>(step)] = r * Eigen::Vector3d(-std::sin(a), 0.0, std::cos(a));
  }
  origin_body_.fill(mount.lever_arm_body);
  if (!mirror_.present()) return;
  mirror_.first_step = std::max(0, mirror_.first_step);
  mirror_.last_step = std::min(kMaxSteps - 1, mirror_.last_step);
  const int middle = (mirror_.first_step + mirror_.last_step) / 2;
  const MirrorPlane plane(mirror_, d_body_[static_cast<std::size_t>(middle)]);
  for (int step = mirror_.first_step; step <= mirror_.last_step; ++step) {
    const auto i = static_cast<std::size_t>(step);
    Eigen::Vector3d out;
    double path_m = 0.0;
    if (!plane.deflect(d_body_[i], out, path_m)) continue;  // cannot happen for a mirror's few steps
    origin_body_[i] = mount.lever_arm_body + path_m * d_body_[i];
    inside_m_[i] = path_m;
    d_body_[i] = out;
  }
}

}  // namespace slant
