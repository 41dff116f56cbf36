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

const char* to_string(HeightMethod m) {
  switch (m) {
    case HeightMethod::kPaper: return "paper";
    case HeightMethod::kTerrain: return "terrain";
  }
  return "?";
}

const char* to_string(GateMethod m) {
  switch (m) {
    case GateMethod::kPaper: return "paper";
    case GateMethod::kTracker: return "tracker";
  }
  return "?";
}

namespace {
ReportedGate from_tracked(const TrackedGate& t) {
  ReportedGate g;
  g.found = t.reported();
  g.left_ned = t.left_ned;
  g.right_ned = t.right_ned;
  g.center_ned = t.center_ned;
  g.normal_ne = t.normal_ne;
  g.width_m = t.width_m;
  g.hits = t.confidence;
  g.candidates = t.candidates;
  return g;
}
}  // namespace

ReportedGate Pipeline::flight_gate() const {
  if (config_.gate_method == GateMethod::kPaper) return reported_gate(result_, GateMethod::kPaper);
  return from_tracked(tracker_.last_reported());
}

ReportedGate reported_gate(const ScanResult& r, GateMethod method) {
  if (method == GateMethod::kTracker) return from_tracked(r.tracked);
  ReportedGate g;
  {
    g.found = r.gate.found;
    g.left_ned = r.gate.best.left_ned;
    g.right_ned = r.gate.best.right_ned;
    g.center_ned = r.gate.center_ned;
    g.normal_ne = r.gate.passage_ne;
    g.width_m = r.gate.width_m;
    g.hits = r.gate.best.hits;
    g.candidates = r.gate.candidates;
  }
  return g;
}

Pipeline::Pipeline(const PipelineConfig& config)
    : config_(config),
      rays_(config.mount),
      height_(config.height),
      terrain_(config.terrain),
      height_filter_(config.height_filter),
      ground_(config.ground),
      boxes_(config.boxes),
      gate_(config.gate),
      tracker_(config.gate_tracker) {}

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
    finish_height(r, HeightStatus::kNoNavigation);
    r.plane.valid = false;
    r.gate = gate_.gate();
    r.tracked = tracker_.gate();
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
        const Eigen::Vector2d view = (cp.p_ned - r.pose.p_ned).head<2>();
        boxes_.add_point(cp.p_ned, view.norm() > 1e-6 ? Eigen::Vector2d(view.normalized()) : Eigen::Vector2d::Zero());
      } else {
        cp.cls = PointClass::kGround;
        // Every second ground return is plenty for 0.5 m cells (a scan has hundreds).
        if (r.ground_points++ % 2 == 0) terrain_.add_ground_point(cp.p_ned, r.scan_index);
      }
    }
  }
  boxes_.end_scan(r.pose.p_ned);

  Eigen::Vector2d approach = r.pose.v_ned.head<2>();
  if (approach.norm() < 0.5) {  // hovering: the nose shows the way
    approach = r_mid.col(0).head<2>();
  }
  r.gate = gate_.score(boxes_, approach);
  r.tracked = tracker_.update(boxes_, r.plane, r.pose.p_ned, approach, r.scan_index, r.t_ns);
  finish_height(r, too_steep ? HeightStatus::kTooSteep : HeightStatus::kValid);
  return r;
}

void Pipeline::finish_height(ScanResult& r, HeightStatus status_override) {
  const HeightEstimate paper = height_.finish(r.t_ns, status_override);
  if (config_.height_method == HeightMethod::kPaper) {
    r.height = paper;
    return;
  }
  HeightEstimate e = paper;
  if (status_override != HeightStatus::kValid) {  // no navigation or too steep: nothing to say
    height_filter_.update(r.t_ns, 0.0, 0.0, false, 0.0, 0.0);
    e.source = HeightSource::kNone;
    r.height = e;
    return;
  }
  // The ground below, from the model; else this scan's median.
  const TerrainQuery below = terrain_.ground_below(r.pose.p_ned.x(), r.pose.p_ned.y());
  bool has = false;
  double z = 0.0, sigma = 0.0, ground_rate = 0.0, rise_sigma = 0.0;
  HeightSource source = HeightSource::kPredicted;
  if (below.ok) {
    has = true;
    z = below.ground_d - r.pose.p_ned.z();
    // Successive queries share most of their cells, so they are not independent
    // measurements: weigh them as one per fresh patch of ground (at least one
    // per query radius of travel), or the filter would claim too much.
    const double speed = std::max(r.pose.v_ned.head<2>().norm(), 0.1);
    const double scans_per_patch = std::clamp(config_.terrain.query_radius_m / speed / 0.025, 1.0, 40.0);
    sigma = std::max(below.sigma_m, 0.01) * std::sqrt(scans_per_patch);
    ground_rate = below.slope_n * r.pose.v_ned.x() + below.slope_e * r.pose.v_ned.y();
    source = HeightSource::kTerrain;
  } else if (paper.valid() && r.plane.valid) {
    // Not seen yet: this scan's median measures the ground ahead (biased over
    // a slope, as the paper says); correct it by the rise of the ground from
    // there to below, as far as the ground seen so far tells it. The rise's
    // uncertainty is common to the next scans too: it bounds the claimed sigma.
    const TerrainRise rise = terrain_.rise_between(r.pose.p_ned.head<2>(), r.plane.point_ned.head<2>());
    has = true;
    z = paper.scan_median_m + (rise.ok ? rise.delta_d : 0.0);
    rise_sigma = rise.ok ? rise.sigma_m : 1e3;
    sigma = std::hypot(config_.scan_height_sigma_m, rise_sigma);
    source = HeightSource::kScan;
  }
  const FilteredHeight& f = height_filter_.update(r.t_ns, r.pose.v_ned.z(), ground_rate, has, z, sigma);
  const double claimed = std::hypot(f.sigma_m, rise_sigma);  // the rise's error is common to the scans the filter averaged
  if (f.valid && claimed <= config_.height_filter.max_sigma_m) {
    e.status = HeightStatus::kValid;
    e.source = source;
    e.height_m = f.height_m;
    e.sigma_m = claimed;
  } else {
    e.status = paper.valid() ? HeightStatus::kGroundNotSeen : paper.status;
    e.source = HeightSource::kNone;
  }
  r.height = e;
}

}  // namespace slant
