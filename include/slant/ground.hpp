#pragma once
// Step 2 of the method: the regression plane that separates ground from
// obstacles. g_rs: PCA line over the NED points of the last scan (main
// direction + centroid). g_rt: PCA line over the support points (centroids) of
// the recent scans — at least min_scans and all of the last min_travel_m of
// travel. The plane spanned by both directions through the current support
// point, lifted by lift_m, is the separator.
#include <array>
#include <cstdint>

#include <Eigen/Core>

namespace slant {

struct GroundConfig {
  double lift_m = 0.1;         // plane lift: above = obstacle
  int min_scans = 20;          // support points used by g_rt, at least
  double min_travel_m = 2.0;   // and all scans of the last this much travel
  // Below this spread of the support points (hovering) g_rt is not trusted:
  // the last trusted direction is kept, or a level one is assumed.
  double min_support_extent_m = 0.5;
  int min_points = 10;         // a scan with fewer points gives no g_rs
};

struct GroundPlane {
  bool valid = false;
  Eigen::Vector3d point_ned = Eigen::Vector3d::Zero();  // support point of the current scan
  Eigen::Vector3d up_ned = Eigen::Vector3d(0, 0, -1);   // unit normal, pointing up (z < 0)
  Eigen::Vector3d scan_dir = Eigen::Vector3d::UnitY();   // g_rs direction
  Eigen::Vector3d track_dir = Eigen::Vector3d::UnitX();  // g_rt direction
  bool track_dir_from_support = false;                   // false: held or assumed level
  double lift_m = 0.1;
  // Height of p above the lifted-free plane [m] (positive up).
  double height_above(const Eigen::Vector3d& p_ned) const { return up_ned.dot(p_ned - point_ned); }
  bool is_obstacle(const Eigen::Vector3d& p_ned) const { return height_above(p_ned) > lift_m; }
};

// Principal direction and centroid of a point set (accumulated incrementally).
class PcaAccumulator {
 public:
  void clear() { n_ = 0; sum_.setZero(); sum_sq_.setZero(); }
  void add(const Eigen::Vector3d& p) {
    if (n_ == 0) origin_ = p;  // sums relative to the first point keep precision far from 0
    const Eigen::Vector3d d = p - origin_;
    ++n_;
    sum_ += d;
    sum_sq_ += d * d.transpose();
  }
  int count() const { return n_; }
  Eigen::Vector3d centroid() const { return origin_ + sum_ / static_cast<double>(n_); }
  Eigen::Matrix3d covariance() const;
  // Main direction (largest eigenvalue) and the eigenvalues, ascending.
  Eigen::Vector3d main_direction(Eigen::Vector3d* eigenvalues = nullptr) const;

 private:
  int n_ = 0;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_sq_ = Eigen::Matrix3d::Zero();
};

class GroundSeparator {
 public:
  static constexpr int kHistory = 512;  // support points kept (> 12 s at 40 Hz)

  explicit GroundSeparator(const GroundConfig& config = {});

  // Per scan: begin_scan(), add_point() for each return, then fit() with the
  // aircraft position (for the travel distance). Returns the plane to classify
  // this scan's points with.
  void begin_scan() { scan_.clear(); }
  void add_point(const Eigen::Vector3d& p_ned) { scan_.add(p_ned); }
  const GroundPlane& fit(const Eigen::Vector3d& aircraft_ned);

  const GroundPlane& plane() const { return plane_; }
  int support_points_used() const { return last_used_; }

 private:
  struct Support {
    Eigen::Vector3d point;
    double travel_m;  // cumulative travel of the aircraft when it was taken
  };
  GroundConfig config_;
  PcaAccumulator scan_;
  std::array<Support, kHistory> history_{};
  int n_history_ = 0;
  int head_ = 0;  // next slot to write
  double travel_m_ = 0.0;
  bool have_last_aircraft_ = false;
  Eigen::Vector3d last_aircraft_ = Eigen::Vector3d::Zero();
  bool have_track_dir_ = false;
  Eigen::Vector3d track_dir_ = Eigen::Vector3d::UnitX();
  GroundPlane plane_;
  int last_used_ = 0;
};

}  // namespace slant
