#pragma once
// Navigation samples as they come from the autopilot (MAVLink ATTITUDE /
// ATTITUDE_QUATERNION and LOCAL_POSITION_NED), stamped with host time.
#include <cstdint>

#include <Eigen/Geometry>

namespace slant {

struct AttitudeSample {
  std::int64_t t_ns = 0;                                     // host time of validity
  Eigen::Quaterniond q_ned_body = Eigen::Quaterniond::Identity();  // body FRD -> NED
};

struct PositionSample {
  std::int64_t t_ns = 0;
  Eigen::Vector3d p_ned = Eigen::Vector3d::Zero();  // body origin, local NED [m]
  Eigen::Vector3d v_ned = Eigen::Vector3d::Zero();  // [m/s]
};

// ZYX Euler (roll, pitch, yaw) [rad] as MAVLink ATTITUDE carries it.
inline Eigen::Quaterniond quaternion_from_euler(double roll, double pitch, double yaw) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
}

}  // namespace slant
