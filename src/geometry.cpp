#include "slant/geometry.hpp"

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

RayTable::RayTable(const Mount& mount) : origin_body_(mount.lever_arm_body) {
  const Eigen::Matrix3d r = laser_to_body(mount).linear();
  for (int step = 0; step < kMaxSteps; ++step) {
    const double a = scan_angle_rad(step);
    d_body_[static_cast<std::size_t>(step)] = r * Eigen::Vector3d(-std::sin(a), 0.0, std::cos(a));
  }
}

}  // namespace slant
