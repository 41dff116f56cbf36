#pragma once
// The true flight: an optional hold at the first waypoint, straight legs
// between waypoints at constant speed, then a hover at the last one (turning at
// the hover yaw rate); attitude = trims + sway, yaw along the leg or fixed.
#include <vector>

#include <Eigen/Core>

#include "slant/sim/scenario.hpp"

namespace slant::sim {

struct TruePose {
  Eigen::Vector3d p_ned = Eigen::Vector3d::Zero();  // body origin
  Eigen::Vector3d v_ned = Eigen::Vector3d::Zero();
  double roll_rad = 0.0, pitch_rad = 0.0, yaw_rad = 0.0;  // ZYX Euler, body FRD -> NED
  Eigen::Vector3d rates_frd_rad_s = Eigen::Vector3d::Zero();  // body rates p, q, r
};

// A pose from elsewhere in the place of the flight (an autopilot's, in a
// closed loop), at flight time t_s.
class PoseOverride {
 public:
  virtual ~PoseOverride() = default;
  virtual TruePose at(double t_s) const = 0;
};

class Trajectory {
 public:
  // From now on every pose comes from `o` (null: the flight again).
  void set_override(const PoseOverride* o) { override_ = o; }

  // duration_s = 0: the flight ends at the last waypoint; longer: hovers there until then.
  Trajectory(const FlightSpec& flight, double duration_s);

  // Flight time [s] from the first waypoint to the end of the flight.
  double end_s() const { return end_s_; }
  // Time at which the last waypoint is reached.
  double path_time_s() const { return path_time_s_; }

  // Pose at flight time t_s (clamped to [0, end]).
  TruePose at(double t_s) const;
  Eigen::Vector3d position(double t_s) const;
  // Time spent in the hover at the end by flight time t_s (0 before it).
  double hover_s(double t_s) const;
  void attitude(double t_s, double& roll_rad, double& pitch_rad, double& yaw_rad) const;

 private:
  struct Leg {
    Eigen::Vector3d start = Eigen::Vector3d::Zero();
    Eigen::Vector3d dir = Eigen::Vector3d::UnitX();  // unit
    double t_begin_s = 0.0, duration_s = 0.0;
    double yaw_rad = 0.0;
  };
  int leg_at(double t_s) const;

  std::vector<Leg> legs_;
  Eigen::Vector3d end_point_ = Eigen::Vector3d::Zero();
  double speed_mps_ = 1.0;
  double path_time_s_ = 0.0, end_s_ = 0.0;
  double roll_trim_rad_ = 0.0, pitch_trim_rad_ = 0.0;
  double sway_rad_ = 0.0, sway_period_s_ = 1.0;
  double hover_yaw_rate_rad_s_ = 0.0;
  const PoseOverride* override_ = nullptr;
};

}  // namespace slant::sim
