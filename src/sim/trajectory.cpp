#include "slant/sim/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace slant::sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
}  // namespace

Trajectory::Trajectory(const FlightSpec& f, double duration_s)
    : speed_mps_(f.speed_mps),
      roll_trim_rad_(f.roll_deg * kDegToRad),
      pitch_trim_rad_(f.pitch_deg * kDegToRad),
      sway_rad_(f.sway_deg * kDegToRad),
      sway_period_s_(f.sway_period_s),
      hover_yaw_rate_rad_s_(f.hover_yaw_rate_dps * kDegToRad) {
  double t = f.start_hold_s;
  for (std::size_t i = 1; i < f.waypoints.size(); ++i) {
    const Eigen::Vector3d a(f.waypoints[i - 1][0], f.waypoints[i - 1][1], f.waypoints[i - 1][2]);
    const Eigen::Vector3d b(f.waypoints[i][0], f.waypoints[i][1], f.waypoints[i][2]);
    const double length_m = (b - a).norm();
    if (length_m <= 0.0) continue;  // a repeated waypoint adds nothing
    Leg leg;
    leg.start = a;
    leg.dir = (b - a) / length_m;
    leg.t_begin_s = t;
    leg.duration_s = length_m / speed_mps_;
    t += leg.duration_s;
    legs_.push_back(leg);
  }
  end_point_ = Eigen::Vector3d(f.waypoints.back()[0], f.waypoints.back()[1], f.waypoints.back()[2]);
  if (f.start_hold_s > 0.0 && !legs_.empty()) {  // the hold: a leg that goes nowhere
    Leg hold = legs_.front();
    hold.t_begin_s = 0.0;
    hold.duration_s = f.start_hold_s;
    hold.dir = Eigen::Vector3d::Zero();
    hold.yaw_rad = std::numeric_limits<double>::quiet_NaN();
    legs_.insert(legs_.begin(), hold);
  }
  // Yaw along the leg; a vertical leg keeps the heading of the leg before it (or after it).
  double last_yaw = f.yaw_along_path ? std::numeric_limits<double>::quiet_NaN() : f.yaw_deg * kDegToRad;
  for (Leg& leg : legs_) {
    if (!f.yaw_along_path) {
      leg.yaw_rad = last_yaw;
    } else if (std::hypot(leg.dir.x(), leg.dir.y()) > 1e-9) {  // (the hold has no direction)
      leg.yaw_rad = std::atan2(leg.dir.y(), leg.dir.x());
      last_yaw = leg.yaw_rad;
    } else {
      leg.yaw_rad = last_yaw;
    }
  }
  // Fill the vertical legs before the first horizontal one.
  double next_yaw = 0.0;
  for (auto it = legs_.rbegin(); it != legs_.rend(); ++it) {
    if (std::isnan(it->yaw_rad)) it->yaw_rad = next_yaw;
    else next_yaw = it->yaw_rad;
  }
  path_time_s_ = t;
  end_s_ = duration_s > 0.0 ? duration_s : path_time_s_;
}

int Trajectory::leg_at(double t_s) const {
  // Few legs: a linear search is cheaper than anything clever.
  const int n = static_cast<int>(legs_.size());
  for (int i = 0; i < n; ++i) {
    const Leg& leg = legs_[static_cast<std::size_t>(i)];
    if (t_s < leg.t_begin_s + leg.duration_s) return i;
  }
  return n;  // hovering at the end
}

Eigen::Vector3d Trajectory::position(double t_s) const {
  if (override_) return override_->at(t_s).p_ned;
  t_s = std::clamp(t_s, 0.0, end_s_);
  const int i = leg_at(t_s);
  if (i >= static_cast<int>(legs_.size())) return end_point_;
  const Leg& leg = legs_[static_cast<std::size_t>(i)];
  return leg.start + (t_s - leg.t_begin_s) * speed_mps_ * leg.dir;
}

double Trajectory::hover_s(double t_s) const { return std::max(0.0, std::clamp(t_s, 0.0, end_s_) - path_time_s_); }

void Trajectory::attitude(double t_s, double& roll_rad, double& pitch_rad, double& yaw_rad) const {
  if (override_) {
    const TruePose p = override_->at(t_s);
    roll_rad = p.roll_rad;
    pitch_rad = p.pitch_rad;
    yaw_rad = p.yaw_rad;
    return;
  }
  t_s = std::clamp(t_s, 0.0, end_s_);
  const int i = std::min(leg_at(t_s), static_cast<int>(legs_.size()) - 1);
  yaw_rad = legs_[static_cast<std::size_t>(i)].yaw_rad + hover_yaw_rate_rad_s_ * hover_s(t_s);
  const double phase = 2.0 * kPi * t_s / sway_period_s_;
  roll_rad = roll_trim_rad_ + sway_rad_ * std::sin(phase);
  pitch_rad = pitch_trim_rad_ + sway_rad_ * std::cos(phase);
}

TruePose Trajectory::at(double t_s) const {
  if (override_) return override_->at(t_s);
  TruePose pose;
  pose.p_ned = position(t_s);
  const double t = std::clamp(t_s, 0.0, end_s_);
  const int i = leg_at(t);
  if (i < static_cast<int>(legs_.size()))
    pose.v_ned = speed_mps_ * legs_[static_cast<std::size_t>(i)].dir;
  attitude(t, pose.roll_rad, pose.pitch_rad, pose.yaw_rad);
  // Body rates from the Euler rates (the heading jumps at waypoints; it turns
  // smoothly only in the hover).
  if (t_s >= 0.0 && t_s <= end_s_) {
    const double w = 2.0 * kPi / sway_period_s_;
    const double roll_dot = sway_rad_ * w * std::cos(w * t);
    const double pitch_dot = -sway_rad_ * w * std::sin(w * t);
    const double yaw_dot = t > path_time_s_ ? hover_yaw_rate_rad_s_ : 0.0;
    const double c = std::cos(pose.roll_rad), s = std::sin(pose.roll_rad);
    const double cp = std::cos(pose.pitch_rad), sp = std::sin(pose.pitch_rad);
    pose.rates_frd_rad_s = Eigen::Vector3d(roll_dot - sp * yaw_dot, c * pitch_dot + s * cp * yaw_dot,
                                           -s * pitch_dot + c * cp * yaw_dot);
  }
  return pose;
}

}  // namespace slant::sim
