#include "slant/ground.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

namespace slant {

Eigen::Matrix3d PcaAccumulator::covariance() const {
  const double n = static_cast<double>(n_);
  const Eigen::Vector3d mean = sum_ / n;
  return sum_sq_ / n - mean * mean.transpose();
}

Eigen::Vector3d PcaAccumulator::main_direction(Eigen::Vector3d* eigenvalues) const {
  // Closed-form 3x3 solver: fixed cost, no allocation.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(covariance());
  if (eigenvalues) *eigenvalues = solver.eigenvalues();
  return solver.eigenvectors().col(2);
}

GroundSeparator::GroundSeparator(const GroundConfig& config) : config_(config) {
  plane_.lift_m = config.lift_m;
}

const GroundPlane& GroundSeparator::fit(const Eigen::Vector3d& aircraft_ned) {
  if (have_last_aircraft_) travel_m_ += (aircraft_ned - last_aircraft_).norm();
  last_aircraft_ = aircraft_ned;
  have_last_aircraft_ = true;

  if (scan_.count() < config_.min_points) {
    plane_.valid = false;
    return plane_;
  }
  const Eigen::Vector3d support = scan_.centroid();
  Eigen::Vector3d scan_dir = scan_.main_direction();

  history_[static_cast<std::size_t>(head_)] = Support{support, travel_m_};
  head_ = (head_ + 1) % kHistory;
  if (n_history_ < kHistory) ++n_history_;

  // g_rt over the newest support points: at least min_scans, and all within
  // the last min_travel_m of travel (bounded by the history while hovering).
  PcaAccumulator track;
  for (int k = 0; k < n_history_; ++k) {
    const Support& s = history_[static_cast<std::size_t>((head_ - 1 - k + kHistory) % kHistory)];
    if (k >= config_.min_scans && travel_m_ - s.travel_m > config_.min_travel_m) break;
    track.add(s.point);
  }
  last_used_ = track.count();

  Eigen::Vector3d eig;
  bool from_support = false;
  if (track.count() >= config_.min_scans) {
    const Eigen::Vector3d dir = track.main_direction(&eig);
    const double extent = 2.0 * std::sqrt(std::max(eig(2), 0.0)) * std::sqrt(3.0);
    const double sin_to_scan = dir.cross(scan_dir).norm();
    if (extent >= config_.min_support_extent_m && sin_to_scan > 0.5) {
      track_dir_ = dir;
      have_track_dir_ = true;
      from_support = true;
    }
  }
  Eigen::Vector3d track_dir = track_dir_;
  if (!have_track_dir_ || track_dir.cross(scan_dir).norm() < 0.5) {
    // Level direction perpendicular to the scan line.
    track_dir = Eigen::Vector3d(-scan_dir.y(), scan_dir.x(), 0.0);
    if (track_dir.norm() < 1e-6) track_dir = Eigen::Vector3d::UnitX();
    track_dir.normalize();
  }
  Eigen::Vector3d up = scan_dir.cross(track_dir);
  if (up.norm() < 1e-9) {
    plane_.valid = false;
    return plane_;
  }
  up.normalize();
  if (up.z() > 0) up = -up;

  plane_.valid = true;
  plane_.point_ned = support;
  plane_.up_ned = up;
  plane_.scan_dir = scan_dir;
  plane_.track_dir = track_dir;
  plane_.track_dir_from_support = from_support;
  plane_.lift_m = config_.lift_m;
  return plane_;
}

}  // namespace slant
