#include "slant/pipeline.hpp"

#include <algorithm>
#include <cmath>

namespace slant {

namespace {
constexpr std::uint32_t kMinValidRangeMm = 20;  // below: SCIP error codes (DMIN is 23)

// Pose of a ray within the sweep, linear between its start and end: the
// rotation over 19 ms is tiny, so a blended matrix is as good as a slerp.
struct SweepPose {
  Eigen::Matrix3d r0, dr;
  Eigen::Vector3d p0, dp;
};
}  // namespace

Pipeline::Pipeline(const PipelineConfig& config)
    : config_(config),
      rays_(config.mount),
      height_(config.height),
      ground_(config.ground),
      boxes_(config.boxes),
      gate_(config.gate) {}

const ScanResult& Pipeline::process(const Scan& scan, const NavBuffer& nav) {
  ScanResult& r = result_;
  r.scan_index = ++scans_;
  r.n_points = r.ground_points = r.obstacle_points = 0;
  height_.begin();

  const int last_step = scan.step_of(scan.count > 0 ? scan.count - 1 : 0);
  const int mid_step = (scan.first_step + last_step) / 2;
  r.t_ns = scan.time_of_step_ns(mid_step);
  r.pose_status = nav.pose_at(r.t_ns, r.pose);
  if (r.pose_status != PoseStatus::kOk || scan.count <= 0) {
    r.height = height_.finish(r.t_ns, HeightStatus::kNoNavigation);
    r.plane.valid = false;
    r.gate = gate_.gate();
    return r;
  }

  SweepPose sweep;
  const Eigen::Matrix3d r_mid = r.pose.q_ned_body.toRotationMatrix();
  sweep.r0 = r_mid;
  sweep.dr.setZero();
  sweep.p0 = r.pose.p_ned;
  sweep.dp.setZero();
  bool deskew = false;
  if (config_.deskew) {
    Pose first, last;
    if (nav.pose_at(scan.time_of_step_ns(scan.first_step), first) == PoseStatus::kOk &&
        nav.pose_at(scan.time_of_step_ns(last_step), last) == PoseStatus::kOk && last_step > scan.first_step) {
      const double span = static_cast<double>(last_step - scan.first_step);
      sweep.r0 = first.q_ned_body.toRotationMatrix();
      sweep.dr = (last.q_ned_body.toRotationMatrix() - sweep.r0) / span;
      sweep.p0 = first.p_ned;
      sweep.dp = (last.p_ned - first.p_ned) / span;
      deskew = true;
    }
  }

  // Tilt of the body z axis from the vertical.
  const double tilt_rad = std::acos(std::clamp(r_mid(2, 2), -1.0, 1.0));
  const bool too_steep = tilt_rad > config_.height.max_tilt_deg * kDegToRad;
  const double min_down = std::cos(config_.height.max_ray_angle_deg * kDegToRad);

  ground_.begin_scan();
  for (int i = 0; i < scan.count; ++i) {
    const int step = scan.step_of(i);
    if (step < 0 || step >= kMaxSteps) continue;
    const std::uint32_t mm = scan.range_mm[static_cast<std::size_t>(i)];
    const double range_m = mm * 1e-3;
    Eigen::Matrix3d rot = sweep.r0;
    Eigen::Vector3d pos = sweep.p0;
    if (deskew) {
      const double k = static_cast<double>(step - scan.first_step);
      rot += k * sweep.dr;
      pos += k * sweep.dp;
    }
    const Eigen::Vector3d& d_body = rays_.direction_body(step);
    const double down = rot.row(2).dot(d_body);  // z_ned of the ray direction
    if (mm < kMinValidRangeMm) {
      if (down > min_down && mm == static_cast<std::uint32_t>(RangeCode::kNoObject)) height_.count_no_return();
      continue;
    }
    if (range_m > config_.max_range_m || config_.self_hit.masks(step, range_m)) continue;
    const Eigen::Vector3d p = pos + rot * (rays_.origin_body() + range_m * d_body);
    ClassifiedPoint& cp = r.points[static_cast<std::size_t>(r.n_points++)];
    cp.p_ned = p;
    cp.step = static_cast<std::int16_t>(step);
    cp.cls = PointClass::kUnclassified;
    ground_.add_point(p);
    // Per-ray height of the body origin above the return: h = |l_g| cos(tau).
    if (down > min_down) height_.add_ray(p.z() - pos.z());
  }

  r.plane = ground_.fit(r.pose.p_ned);
  boxes_.begin_scan(r.scan_index);
  if (r.plane.valid) {
    for (int i = 0; i < r.n_points; ++i) {
      ClassifiedPoint& cp = r.points[static_cast<std::size_t>(i)];
      if (r.plane.is_obstacle(cp.p_ned)) {
        cp.cls = PointClass::kObstacle;
        ++r.obstacle_points;
        boxes_.add_point(cp.p_ned);
      } else {
        cp.cls = PointClass::kGround;
        ++r.ground_points;
      }
    }
  }
  boxes_.end_scan(r.pose.p_ned);

  Eigen::Vector2d approach = r.pose.v_ned.head<2>();
  if (approach.norm() < 0.5) {  // hovering: the nose shows the way
    approach = r_mid.col(0).head<2>();
  }
  r.gate = gate_.score(boxes_, approach);
  r.height = height_.finish(r.t_ns, too_steep ? HeightStatus::kTooSteep : HeightStatus::kValid);
  return r;
}

}  // namespace slant
