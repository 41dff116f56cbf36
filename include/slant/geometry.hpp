#pragma once
// Frames and transforms (design.md): local NED (g), body FRD (b), laser (l).
// The scan plane is the x_l-z_l plane, z_l is the centre ray (step 540),
// x_l is parallel to y_b and z_l is pitched down from x_b by kappa.
#include <array>

#include <Eigen/Geometry>

#include "slant/scan.hpp"

namespace slant {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;
inline constexpr double kStepAngleRad = 2.0 * kPi / kStepsPerTurn;  // 0.25 deg

// How the scanner sits on the airframe.
struct Mount {
  double kappa_rad = 12.0 * kDegToRad;                        // downward tilt of the centre ray
  double roll_rad = 0.0;                                      // scan plane roll about the centre ray
  Eigen::Vector3d lever_arm_body = Eigen::Vector3d::Zero();  // scanner origin, FRD [m]
  bool upside_down = false;                                   // turned 180 deg about the centre ray
};

// Scan angle of a step, counter-clockwise seen from the sensor's top.
inline double scan_angle_rad(int step) { return (step - kFrontStep) * kStepAngleRad; }

// Laser -> body as a homogeneous transform.
Eigen::Isometry3d laser_to_body(const Mount& mount);

// Body -> local NED from the attitude and the body origin's position.
inline Eigen::Isometry3d body_to_ned(const Eigen::Quaterniond& q_ned_body,
                                     const Eigen::Vector3d& p_ned) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q_ned_body.toRotationMatrix();
  t.translation() = p_ned;
  return t;
}

// Unit ray direction of a step in the body frame:
// d_b = (cos a cos k, -sin a, cos a sin k) upright, +sin a upside down.
Eigen::Vector3d ray_direction_body(int step, const Mount& mount);

// Ray directions of every step, computed once for a mount.
class RayTable {
 public:
  explicit RayTable(const Mount& mount);
  const Eigen::Vector3d& direction_body(int step) const { return d_body_[static_cast<std::size_t>(step)]; }
  const Eigen::Vector3d& origin_body() const { return origin_body_; }

 private:
  std::array<Eigen::Vector3d, kMaxSteps> d_body_;
  Eigen::Vector3d origin_body_;
};

// Returns from the airframe itself: anything closer than min_range_m, and
// whole step intervals that look at a leg or the skid (configured per airframe).
struct SelfHitMask {
  static constexpr int kMaxIntervals = 8;
  double min_range_m = 0.30;
  int n_intervals = 0;
  std::array<std::array<int, 2>, kMaxIntervals> step_intervals{};  // inclusive [first, last]

  bool masks(int step, double range_m) const {
    if (range_m < min_range_m) return true;
    for (int i = 0; i < n_intervals; ++i) {
      const auto& iv = step_intervals[static_cast<std::size_t>(i)];
      if (step >= iv[0] && step <= iv[1]) return true;
    }
    return false;
  }
};

}  // namespace slant
