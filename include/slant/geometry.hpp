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

// A small plane mirror in front of the last steps of the scan (the ones that
// would look at the airframe): it turns their rays to the ground below, so
// that they measure the height directly, in a hover too. It is fixed to the
// scanner and given by where the middle deflected step's ray meets it and
// where that ray goes after it.
struct Mirror {
  int first_step = 0, last_step = -1;  // the steps it deflects (none while last < first)
  double range_m = 0.05;               // scanner to mirror along the middle step's ray [m]
  double tilt_forward_rad = 0.0;       // the middle deflected ray's tilt from straight down (body),
  double tilt_right_rad = 0.0;         //   toward the nose and toward the right
  bool present() const { return last_step >= first_step; }
  bool deflects(int step) const { return step >= first_step && step <= last_step; }
  bool operator==(const Mirror& o) const {
    return first_step == o.first_step && last_step == o.last_step && range_m == o.range_m &&
           tilt_forward_rad == o.tilt_forward_rad && tilt_right_rad == o.tilt_right_rad;
  }
};

// How the scanner sits on the airframe.
struct Mount {
  double kappa_rad = 12.0 * kDegToRad;                        // downward tilt of the centre ray
  double roll_rad = 0.0;                                      // scan plane roll about the centre ray
  Eigen::Vector3d lever_arm_body = Eigen::Vector3d::Zero();  // scanner origin, FRD [m]
  bool upside_down = false;                                   // turned 180 deg about the centre ray
  Mirror mirror;
};

// The mirror's plane, for rays leaving the scanner (body frame directions).
// Its normal halves the turn from the middle step's ray to the deflected one.
class MirrorPlane {
 public:
  MirrorPlane(const Mirror& mirror, const Eigen::Vector3d& middle_ray_body);
  // The deflected direction of ray u, and the path from the scanner to the
  // mirror along it (false if u misses the mirror's face).
  bool deflect(const Eigen::Vector3d& u, Eigen::Vector3d& out, double& path_m) const;
  const Eigen::Vector3d& normal() const { return normal_; }

 private:
  Eigen::Vector3d normal_;
  double distance_m_;  // from the scanner to the plane along the normal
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

// Ray geometry of every step, computed once for a mount. A ray leaves the
// scanner, or the mirror for the steps it deflects: a range r measured along
// the whole path puts the return at origin + (r - inside) * direction.
class RayTable {
 public:
  explicit RayTable(const Mount& mount);
  const Eigen::Vector3d& direction_body(int step) const { return d_body_[static_cast<std::size_t>(step)]; }
  const Eigen::Vector3d& origin_body(int step) const { return origin_body_[static_cast<std::size_t>(step)]; }
  double inside_m(int step) const { return inside_m_[static_cast<std::size_t>(step)]; }
  bool deflected(int step) const { return mirror_.deflects(step); }
  Eigen::Vector3d point_body(int step, double range_m) const {
    const auto i = static_cast<std::size_t>(step);
    return origin_body_[i] + (range_m - inside_m_[i]) * d_body_[i];
  }

 private:
  // Per step, so that a ray's point costs the same with a mirror or without.
  std::array<Eigen::Vector3d, kMaxSteps> d_body_;
  std::array<Eigen::Vector3d, kMaxSteps> origin_body_;
  std::array<double, kMaxSteps> inside_m_{};
  Mirror mirror_;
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
