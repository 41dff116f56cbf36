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
  g.waypoint_ned = t.waypoint_ned;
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
    g.waypoint_ned = Eigen::Vector3d(r.gate.center_ned.x(), r.gate.center_ned.y(), r.pose.p_ned.z());
    g.width_m = r.gate.width_m;
    g.hits = r.gate.best.hits;
    g.candidates = r.gate.candidates;
  }
  return g;
}

Pipeline::Pipeline(const PipelineConfig& config)
    : config_(config),
      nav_offset_ns_(std::llround(config.nav_time_offset_ms * 1e6)),
      slope_prior_{config.level_prior_share, std::tan(config.level_prior_deg * kDegToRad),
                   std::tan(config.slope_prior_deg * kDegToRad)},
      rays_(config.mount),
      prefilter_(config.prefilter),
      height_(config.height),
      terrain_(config.terrain),
      height_filter_(config.height_filter),
      scan_noise_(config.scan_height_sigma_m),
      ground_(config.ground),
      boxes_(config.boxes),
      gate_(config.gate),
      tracker_(config.gate_tracker) {}

const ScanResult& Pipeline::process(const Scan& raw_scan, const NavBuffer& nav) {
  const Scan& scan = prefilter_.apply(raw_scan);
  ScanResult& r = result_;
  r.scan_index = ++scans_;
  r.n_points = r.ground_points = r.obstacle_points = 0;
  height_.begin();
  mirror_rays_ = 0;

  const int last_step = scan.step_of(scan.count > 0 ? scan.count - 1 : 0);
  const int mid_step = (scan.first_step + last_step) / 2;
  r.t_ns = scan.time_of_step_ns(mid_step);
  r.pose_status = nav.pose_at(r.t_ns, r.pose, nav_offset_ns_);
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
  bool deskew = false;  // a pose per step: sweep.dr and sweep.dp apply
  if (config_.sweep_motion && !config_.deskew && scan.count > 1) {
    const double period_s = static_cast<double>(scan.step_period_ns) * 1e-9;
    sweep.p0 = r.pose.p_ned + r.pose.v_ned * (static_cast<double>(scan.first_step - mid_step) * period_s);
    sweep.dp = r.pose.v_ned * period_s;
    deskew = true;
  }
  if (config_.deskew) {
    Pose first, last;
    if (nav.pose_at(scan.time_of_step_ns(scan.first_step), first, nav_offset_ns_) == PoseStatus::kOk &&
        nav.pose_at(scan.time_of_step_ns(last_step), last, nav_offset_ns_) == PoseStatus::kOk &&
        last_step > scan.first_step) {
      const double span = static_cast<double>(last_step - scan.first_step);
      sweep.r0 = first.q_ned_body.toRotationMatrix();
      sweep.dr = (last.q_ned_body.toRotationMatrix() - sweep.r0) / span;
      sweep.p0 = first.p_ned;
      sweep.dp = (last.p_ned - first.p_ned) / span;
      deskew = true;
    }
  }
  const bool turning = deskew && config_.deskew;  // the attitude too, not only the position

  // Tilt of the body z axis from the vertical.
  const double tilt_rad = std::acos(std::clamp(r_mid(2, 2), -1.0, 1.0));
  const bool too_steep = tilt_rad > config_.height.max_tilt_deg * kDegToRad;
  const double min_down = std::cos(config_.height.max_ray_angle_deg * kDegToRad);

  const Eigen::Vector2d nose = r_mid.col(0).head<2>();
  track_heading_ = nose.norm() > 1e-6 ? Eigen::Vector2d(nose.normalized()) : Eigen::Vector2d::UnitX();
  track_origin_ne_ = r.pose.p_ned.head<2>();
  track_sum_ne_.setZero();
  track_sum_d_ = 0.0;
  track_points_ = 0;
  track_sum_y_ = track_sum_yy_ = track_sum_yd_ = track_sum_dd_ = 0.0;
  ground_.begin_scan();
  for (int i = 0; i < scan.count; ++i) {
    const int step = scan.step_of(i);
    if (step < 0 || step >= kMaxSteps) continue;
    const std::uint32_t mm = scan.range_mm[static_cast<std::size_t>(i)];
    const double range_m = mm * 1e-3;
    const Eigen::Vector3d& d_body = rays_.direction_body(step);
    const double k = deskew ? static_cast<double>(step - scan.first_step) : 0.0;
    const bool deflected = rays_.deflected(step);
    if (mm < kMinValidRangeMm && !deflected) {
      // No return (more than half the rays of a scan): only whether it looked
      // down counts, which needs the last row of the ray's rotation alone.
      if (mm == static_cast<std::uint32_t>(RangeCode::kNoObject)) {
        Eigen::RowVector3d down_row = sweep.r0.row(2);
        if (turning) down_row += k * sweep.dr.row(2);
        if (down_row.dot(d_body) > min_down) height_.count_no_return();
      }
      continue;
    }
    Eigen::Matrix3d rot = sweep.r0;
    Eigen::Vector3d pos = sweep.p0;
    if (deskew) {
      if (turning) rot += k * sweep.dr;
      pos += k * sweep.dp;
    }
    if (deflected) {  // by the mirror, to right below: a height of its own
      if (mm >= kMinValidRangeMm && range_m <= config_.max_range_m && mirror_rays_ < kMaxMirrorRays &&
          rot.row(2).dot(d_body) > min_down)
        mirror_d_[static_cast<std::size_t>(mirror_rays_++)] = (pos + rot * rays_.point_body(step, range_m)).z();
      continue;
    }
    const double down = rot.row(2).dot(d_body);  // z_ned of the ray direction
    if (range_m > config_.max_range_m || config_.self_hit.masks(step, range_m)) continue;
    const Eigen::Vector3d p = pos + rot * rays_.point_body(step, range_m);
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
        boxes_.add_point(cp.p_ned, view.norm() > 1e-6 ? Eigen::Vector2d(view.normalized()) : Eigen::Vector2d::Zero(),
                         r.plane.height_above(cp.p_ned));
      } else {
        cp.cls = PointClass::kGround;
        // Every second ground return is plenty for 0.5 m cells (a scan has hundreds).
        if (r.ground_points++ % 2 == 0) add_terrain_point(cp.p_ned, r.scan_index);
      }
    }
  }
  boxes_.end_scan(r.pose.p_ned);
  if (r.plane.valid) add_level_runs(r);

  Eigen::Vector2d approach = r.pose.v_ned.head<2>();
  if (approach.norm() < 0.5) {  // hovering: the nose shows the way
    approach = r_mid.col(0).head<2>();
  }
  r.gate = gate_.score(boxes_, approach);
  r.tracked = tracker_.update(boxes_, r.pose.p_ned, approach, r.scan_index, r.t_ns);
  finish_height(r, too_steep ? HeightStatus::kTooSteep : HeightStatus::kValid);
  return r;
}

void Pipeline::add_terrain_point(const Eigen::Vector3d& p, std::int64_t scan) {
  terrain_.add_ground_point(p, scan);
  const Eigen::Vector2d rel = p.head<2>() - track_origin_ne_;
  const double along = rel.dot(track_heading_);
  const double aside = rel.x() * track_heading_.y() - rel.y() * track_heading_.x();
  if (along > 0.0 && std::abs(aside) <= config_.terrain.query_radius_m) {
    track_sum_ne_ += p.head<2>();
    track_sum_d_ += p.z();
    ++track_points_;
    track_sum_y_ += aside;
    track_sum_yy_ += aside * aside;
    track_sum_yd_ += aside * p.z();
    track_sum_dd_ += p.z() * p.z();
  }
}

// Obstacle returns in level runs along the scan line, as long as a platform's
// top and longer than any post: ground for the height below, not for the split.
void Pipeline::add_level_runs(ScanResult& r) {
  constexpr double kLevelStep_m = 0.05;  // height change between neighbouring returns of a level run
  int begin = 0;
  while (begin < r.n_points) {
    if (r.points[static_cast<std::size_t>(begin)].cls != PointClass::kObstacle) {
      ++begin;
      continue;
    }
    int end = begin + 1;
    while (end < r.n_points) {
      const ClassifiedPoint& a = r.points[static_cast<std::size_t>(end - 1)];
      const ClassifiedPoint& b = r.points[static_cast<std::size_t>(end)];
      if (b.cls != PointClass::kObstacle || std::abs(b.p_ned.z() - a.p_ned.z()) > kLevelStep_m ||
          (b.p_ned - a.p_ned).head<2>().norm() > 0.5)
        break;
      ++end;
    }
    const Eigen::Vector2d span = (r.points[static_cast<std::size_t>(end - 1)].p_ned -
                                  r.points[static_cast<std::size_t>(begin)].p_ned).head<2>();
    if (span.norm() >= config_.level_run_min_m)
      for (int i = begin; i < end; i += 2) add_terrain_point(r.points[static_cast<std::size_t>(i)].p_ned, r.scan_index);
    begin = end;
  }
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
  // The ground this scan saw (its down coordinate): the stream the white
  // error of a per-scan median is learnt from.
  // Where this scan's line meets the ground on the track ahead (its part
  // that will pass below), and how deep: the track point when enough of the
  // line lies there, else the whole line's (the regression plane's support
  // point, the scan median).
  constexpr int kMinTrackPoints = 8;
  const bool on_track = track_points_ >= kMinTrackPoints;
  Eigen::Vector2d seen_ne = r.plane.valid ? Eigen::Vector2d(r.plane.point_ned.head<2>()) : r.pose.p_ned.head<2>();
  double line_d = paper.scan_median_m + r.pose.p_ned.z();
  if (on_track) {
    seen_ne = track_sum_ne_ / track_points_;
    line_d = track_sum_d_ / track_points_;
  }
  const bool line_seen = paper.valid() && r.plane.valid;
  // The same place from the navigation's position and heading only: the
  // line's own points move with the attitude error along the ray (a pitch
  // error makes a line deeper and nearer at once), which a fit of depth over
  // position would take for a slope. The distance ahead is smoothed over
  // about a second so that one line's error does not move its own place.
  if (line_seen) {
    const double lead = (seen_ne - r.pose.p_ned.head<2>()).norm();
    line_lead_m_ = line_lead_m_ > 0.0 ? line_lead_m_ + (lead - line_lead_m_) / 40.0 : lead;
  }
  const Eigen::Vector2d below_ne = r.pose.p_ned.head<2>(), placed_ne = below_ne + line_lead_m_ * track_heading_;
  if (line_seen) {
    scan_noise_.add(line_d);
    lines_.add(seen_ne, placed_ne, line_d);
  }
  if (on_track) {
    const double n = track_points_;
    const double s_yy = track_sum_yy_ - track_sum_y_ * track_sum_y_ / n;
    const double s_yd = track_sum_yd_ - track_sum_y_ * track_sum_d_ / n;
    const double s_dd = track_sum_dd_ - track_sum_d_ * track_sum_d_ / n;
    if (s_yy > 0.0) {
      // A stray return in the band (a post's foot, a mixed pixel) counts as
      // no more than a 0.3 m scatter.
      constexpr double kMaxLineVar_m2 = 0.09;
      const double scatter = std::clamp((s_dd - s_yd * s_yd / s_yy) / (n - 2.0), 0.0, kMaxLineVar_m2);
      constexpr int kDepartureMemory = 80;
      departure_lines_ = std::min(departure_lines_ + 1, kDepartureMemory);
      ground_departure_var_ += (scatter - ground_departure_var_) / departure_lines_;
    }
  }
  // The ground below, from the model; else this scan's median, carried to below.
  const double line_sigma = std::sqrt(scan_noise_.variance());
  const TerrainQuery below = terrain_.ground_below(r.pose.p_ned.x(), r.pose.p_ned.y(), line_sigma);
  bool has = false;
  double z = 0.0, sigma = 0.0, common = 0.0, ground_rate = 0.0;
  HeightSource source = HeightSource::kPredicted;
  // Data right below, or within a cell of it, is the ground below. With
  // data only further off the plane is extrapolated (the first metres over
  // new ground, a shadow behind a step): this scan's line, carried to below,
  // says more, and the model is kept for scans without one.
  const bool scan_usable = paper.valid() && r.plane.valid;
  const LineProfile::Shadow shadow = lines_.shadow_below(below_ne);
  constexpr int kMinMirrorRays = 3;
  if (mirror_rays_ >= kMinMirrorRays) {
    // Measured right below: no slope to carry, and an attitude error only
    // tilts a vertical ray (second order). The white error is the rays'
    // spread, over as many rays.
    double* d = mirror_d_.data();
    const double median_d = median_in_place(d, mirror_rays_);
    for (int i = 0; i < mirror_rays_; ++i) d[i] = std::abs(d[i] - median_d);
    const double spread = 1.4826 * median_in_place(d, mirror_rays_);
    has = true;
    z = median_d - r.pose.p_ned.z();
    sigma = std::hypot(spread, config_.range_sigma_m) / std::sqrt(static_cast<double>(mirror_rays_));
    common = 0.0;
    source = HeightSource::kMirror;
  } else if (shadow.found) {
    // Hidden behind a rim: no ground right below was seen, and the ground
    // seen beyond the shadow is where the hidden ground most likely is.
    has = true;
    z = shadow.far_ground_d - r.pose.p_ned.z();
    sigma = 0.01;
    common = std::hypot(line_sigma / std::sqrt(static_cast<double>(shadow.lines)), config_.unseen_ground_sigma_m);
    source = HeightSource::kTerrain;
  } else if (below.ok && (below.gap_m <= config_.terrain.cell_m || !scan_usable)) {
    has = true;
    z = below.ground_d - r.pose.p_ned.z();
    // Successive queries share most of their cells: their errors are common,
    // not averaged by the filter. The cells hold the points of the scan lines
    // that crossed them, each line with its own attitude error (the learnt
    // line noise), and the ground departs from the plane through them.
    const double line_var = scan_noise_.variance();
    sigma = 0.01;
    common = std::sqrt(line_var * below.leverage / std::max(1, below.scans) +
                       std::max(below.misfit_m * below.misfit_m, ground_departure_var_));
    // No data right below, only around it: the plane is carried over a shadow
    // (behind a step, into a ditch), where the ground may lie anywhere lower.
    if (below.gap_m > config_.terrain.cell_m) common = std::hypot(common, config_.unseen_ground_sigma_m);
    ground_rate = below.slope_n * r.pose.v_ned.x() + below.slope_e * r.pose.v_ned.y();
    source = HeightSource::kTerrain;
  } else if (scan_usable) {
    // Not seen yet: this scan's median measures the ground ahead (biased over
    // a slope, as the paper says); correct it by the rise of the ground from
    // there to below, as far as the lines seen so far tell it, the slope prior
    // where they tell little. The rise's error is common to the next scans
    // too: the filter does not average it away.
    const TerrainRise rise =
        lines_.rise_between(below_ne, seen_ne, line_sigma, slope_prior_, config_.terrain.rise_radius_m);
    const double delta = rise.ok ? rise.delta_d : 0.0;
    common = rise.ok ? rise.sigma_m : (below_ne - seen_ne).norm() * slope_prior_.sigma();
    common = std::hypot(common, config_.unseen_ground_sigma_m);
    has = true;
    z = line_d - r.pose.p_ned.z() + delta;
    sigma = std::sqrt(scan_noise_.variance());
    source = HeightSource::kScan;
  }
  // Off the ground the model has seen: what the estimate carried from it
  // holds below only as far as the ground goes on as it was.
  if (has && source != HeightSource::kTerrain && source != HeightSource::kMirror &&
      last_height_source_ == HeightSource::kTerrain)
    height_filter_.widen(config_.unseen_ground_sigma_m);
  // Past a rim into its shadow: the ground below is now the far side, not the
  // ground the estimate was following; a jump the gate must not hold back,
  // where the lines tell it clearly (the difference of two means of
  // shadow.lines lines, each with the line noise) and not from noise alone.
  if (has && shadow.found && !last_in_shadow_ &&
      shadow.drop_m > 3.0 * line_sigma * std::sqrt(2.0 / std::max(1, shadow.lines)))
    height_filter_.reset();
  double correlation = 0.0;
  if (has && source == last_height_source_ && shadow.found == last_in_shadow_) {
    correlation = source == HeightSource::kTerrain
                      ? std::exp(-(r.pose.p_ned.head<2>() - last_height_ne_).norm() /
                                 (2.0 * config_.terrain.query_radius_m))
                      : 1.0;
  }
  if (has) {
    last_in_shadow_ = shadow.found;
    last_height_source_ = source;
    last_height_ne_ = r.pose.p_ned.head<2>();
  }
  height_filter_.gate_measurements(source == HeightSource::kMirror || scan_noise_.learnt());
  const FilteredHeight& f =
      height_filter_.update(r.t_ns, r.pose.v_ned.z(), ground_rate, has, z, sigma, common, correlation);
  if (f.valid) {
    e.status = HeightStatus::kValid;
    e.source = source;  // kPredicted where this scan measured nothing
    e.height_m = f.height_m;
    // (Not below a mirror: a vertical ray's length hardly changes with a tilt.)
    const bool from_mirror = (has ? source : last_height_source_) == HeightSource::kMirror;
    const double bias_m = from_mirror ? 0.0
                                      : std::max(f.height_m, 0.0) / std::max(std::tan(config_.mount.kappa_rad), 0.02) *
                                            std::tan(config_.attitude_bias_sigma_deg * kDegToRad);
    e.sigma_m = std::sqrt(f.sigma_m * f.sigma_m + bias_m * bias_m +
                          config_.range_sigma_m * config_.range_sigma_m);
  } else {
    e.status = paper.valid() ? HeightStatus::kGroundNotSeen : paper.status;
    e.source = HeightSource::kNone;
  }
  r.height = e;
}

}  // namespace slant
