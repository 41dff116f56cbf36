#include "outputs.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace slant::daemon {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kSectors = 72;
constexpr double kSectorDeg = 5.0;

std::uint16_t clamp_cm(double cm, std::uint16_t lo, std::uint16_t hi) {
  if (!(cm >= lo)) return lo;  // NaN too
  if (cm > hi) return hi;
  return static_cast<std::uint16_t>(std::lround(cm));
}

// Angle wrapped into [-180, 180).
double wrap_deg(double a) {
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0) a += 360.0;
  return a - 180.0;
}

}  // namespace

HeightRange height_range(double kappa_rad, double max_range_m) {
  HeightRange r;
  const double max_cm = max_range_m * std::sin(kappa_rad) * 100.0;
  r.max_cm = clamp_cm(max_cm, static_cast<std::uint16_t>(r.min_cm + 1), 65534);
  return r;
}

std::uint8_t covariance_cm2(double sigma_m) {
  if (!(sigma_m > 0.0) || !std::isfinite(sigma_m)) return 255;
  const double var_cm2 = (sigma_m * 100.0) * (sigma_m * 100.0);
  if (var_cm2 >= 254.0) return 254;
  return static_cast<std::uint8_t>(std::max(1L, std::lround(var_cm2)));
}

std::uint8_t signal_quality_pct(double sigma_m) {
  if (!(sigma_m > 0.0) || !std::isfinite(sigma_m)) return 0;
  constexpr double kBestSigma = 0.02, kWorstSigma = 0.5;
  constexpr double kBest = 100.0, kWorst = 10.0;
  if (sigma_m <= kBestSigma) return static_cast<std::uint8_t>(kBest);
  if (sigma_m >= kWorstSigma) return static_cast<std::uint8_t>(kWorst);
  const double f = std::log(sigma_m / kBestSigma) / std::log(kWorstSigma / kBestSigma);
  return static_cast<std::uint8_t>(std::lround(kBest - (kBest - kWorst) * f));
}

double body_z_distance_m(double height_m, const Eigen::Quaterniond& q_ned_body) {
  const double cos_tilt = q_ned_body.normalized().toRotationMatrix()(2, 2);
  if (!(cos_tilt > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return height_m / cos_tilt;
}

mavlink::DistanceSensor distance_sensor_message(const HeightEstimate& height,
                                                const Eigen::Quaterniond& q_ned_body,
                                                std::int64_t t_ns, const HeightRange& range,
                                                std::uint8_t id) {
  mavlink::DistanceSensor m;
  m.time_boot_ms = boot_ms(t_ns);
  m.min_distance_cm = range.min_cm;
  m.max_distance_cm = range.max_cm;
  const double distance_m = body_z_distance_m(height.height_m, q_ned_body);
  // Body z not pointing down (NaN): beyond max, which both autopilots reject,
  // rather than the floor clamp_cm makes of a NaN.
  m.current_distance_cm = std::isnan(distance_m)
                              ? static_cast<std::uint16_t>(range.max_cm + 1)
                              : clamp_cm(distance_m * 100.0, range.min_cm, range.max_cm);
  m.type = mavlink::kMavDistanceSensorLaser;
  m.id = id;
  m.orientation = mavlink::kMavSensorRotationPitch270;
  m.covariance_cm2 = covariance_cm2(height.sigma_m);
  m.signal_quality_pct = signal_quality_pct(height.sigma_m);
  return m;
}

double yaw_of(const Eigen::Quaterniond& q_ned_body) {
  const Eigen::Vector3d x = q_ned_body * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}

void obstacle_distance_message(const BoxMerger& boxes, const Pose& pose, std::int64_t t_ns,
                               const SectorConfig& config, mavlink::ObstacleDistance& out) {
  out = mavlink::ObstacleDistance{};
  out.time_usec = boot_us(t_ns);
  out.sensor_type = mavlink::kMavDistanceSensorLaser;
  out.increment_deg = static_cast<std::uint8_t>(kSectorDeg);
  out.increment_deg_f = static_cast<float>(kSectorDeg);
  out.angle_offset_deg = 0.0f;
  out.min_distance_cm = config.min_cm;
  out.max_distance_cm = config.max_cm;
  out.frame = mavlink::kMavFrameBodyFrd;
  const auto none = static_cast<std::uint16_t>(config.max_cm + 1);
  for (int i = 0; i < kSectors; ++i) {
    const double centre = wrap_deg(i * kSectorDeg);
    out.distances_cm[static_cast<std::size_t>(i)] =
        std::abs(centre) <= config.half_fov_deg ? none : mavlink::ObstacleDistance::kUnknown;
  }
  const double yaw_deg = yaw_of(pose.q_ned_body) * 180.0 / kPi;
  const Eigen::Vector2d p(pose.p_ned.x(), pose.p_ned.y());
  const double d = pose.p_ned.z();
  // The scan plane holds the body y axis and the centre ray, tilted down by kappa.
  const Eigen::Vector3d plane_normal =
      pose.q_ned_body *
      Eigen::Vector3d(-std::sin(config.kappa_rad), 0.0, std::cos(config.kappa_rad));
  for (int b = 0; b < boxes.size(); ++b) {
    const Box& box = boxes[b];
    // Down is positive: the box spans min_d (top) .. max_d (bottom).
    const bool at_altitude = d >= box.min_ned.z() - config.vertical_margin_m &&
                             d <= box.max_ned.z() + config.vertical_margin_m;
    bool top_unseen = false;
    if (!at_altitude && std::abs(plane_normal.z()) > 1e-6) {
      // Depth of the scan plane over the box: n . (x - p) = 0 solved for x_d.
      const Eigen::Vector3d c = box.centroid();
      const double plane_d = d - (plane_normal.x() * (c.x() - p.x()) +
                                  plane_normal.y() * (c.y() - p.y())) / plane_normal.z();
      top_unseen = box.min_ned.z() <= plane_d + config.top_tolerance_m;
    }
    if (!at_altitude && !top_unseen) continue;
    // Nearest point of the footprint rectangle.
    const Eigen::Vector2d lo(box.min_ned.x(), box.min_ned.y());
    const Eigen::Vector2d hi(box.max_ned.x(), box.max_ned.y());
    const Eigen::Vector2d nearest = p.cwiseMax(lo).cwiseMin(hi);
    const double dist_m = (nearest - p).norm();
    const double dist_cm = dist_m * 100.0;
    if (dist_cm > config.max_cm) continue;
    const auto value = clamp_cm(dist_cm, config.min_cm, config.max_cm);
    int first = 0, last = kSectors - 1;  // inside the footprint: every sector
    if (dist_m > 1e-9) {
      // Angular extent of the footprint seen from the aircraft, relative to
      // the bearing of its nearest point (less than 180 deg from outside).
      const Eigen::Vector2d to_near = nearest - p;
      const double ref = std::atan2(to_near.y(), to_near.x()) * 180.0 / kPi;
      double a_min = 0.0, a_max = 0.0;
      const Eigen::Vector2d corners[4] = {lo, hi, {lo.x(), hi.y()}, {hi.x(), lo.y()}};
      for (const Eigen::Vector2d& c : corners) {
        const Eigen::Vector2d v = c - p;
        const double a = wrap_deg(std::atan2(v.y(), v.x()) * 180.0 / kPi - ref);
        a_min = std::min(a_min, a);
        a_max = std::max(a_max, a);
      }
      // Relative to the nose, sector i covers [i*5 - 2.5, i*5 + 2.5).
      const double rel_min = ref - yaw_deg + a_min;
      const double rel_max = ref - yaw_deg + a_max;
      first = static_cast<int>(std::floor((rel_min + kSectorDeg / 2) / kSectorDeg));
      last = static_cast<int>(std::floor((rel_max + kSectorDeg / 2) / kSectorDeg));
      if (last - first >= kSectors) last = first + kSectors - 1;
    }
    for (int s = first; s <= last; ++s) {
      const int i = ((s % kSectors) + kSectors) % kSectors;
      std::uint16_t& slot = out.distances_cm[static_cast<std::size_t>(i)];
      if (slot > config.max_cm || value < slot) slot = value;
    }
  }
}

mavlink::ObstacleBox box_message(const Box& box, std::int64_t t_ns, std::uint16_t count,
                                 std::uint8_t flags) {
  mavlink::ObstacleBox m;
  m.time_usec = boot_us(t_ns);
  m.id = static_cast<std::uint16_t>(box.id & 0xffffu);
  m.count = count;
  const Eigen::Vector3d c = box.centroid();
  for (int k = 0; k < 3; ++k) {
    m.min_ned[static_cast<std::size_t>(k)] = static_cast<float>(box.min_ned[k]);
    m.max_ned[static_cast<std::size_t>(k)] = static_cast<float>(box.max_ned[k]);
    m.centroid_ned[static_cast<std::size_t>(k)] = static_cast<float>(c[k]);
  }
  m.hits = static_cast<std::uint32_t>(std::max(0, box.hits));
  m.flags = flags;
  return m;
}

void GateOutput::track(const Eigen::Vector3d& center_ned) {
  const bool same = state_ != mavlink::GateState::kNone &&
                    (center_ned.head<2>() - center_ned_.head<2>()).norm() < 1.0;
  if (!same) {
    if (++track_id_ == 0) track_id_ = 1;
    seen_in_row_ = 0;
    have_along_ = false;
    state_ = mavlink::GateState::kTentative;
  }
}

void GateOutput::update(const ScanResult& r, GateMethod method) {
  if (method == GateMethod::kPaper) {
    update_paper(r);
    return;
  }
  const TrackedGate& g = r.tracked;
  if (g.state == slant::GateState::kNone) {
    state_ = mavlink::GateState::kNone;
    return;
  }
  track(g.center_ned);
  switch (g.state) {
    case slant::GateState::kTentative: state_ = mavlink::GateState::kTentative; break;
    case slant::GateState::kConfirmed: state_ = mavlink::GateState::kConfirmed; break;
    case slant::GateState::kPassed: state_ = mavlink::GateState::kPassed; break;
    case slant::GateState::kNone: break;
  }
  left_id_ = g.left_id;
  right_id_ = g.right_id;
  left_ned_ = g.left_ned;
  right_ned_ = g.right_ned;
  center_ned_ = g.center_ned;
  normal_ne_ = g.normal_ne;
  width_m_ = g.width_m;
  hits_ = g.confidence;
  waypoint_ned_ = g.waypoint_ned;
  approach_yaw_rad_ = g.approach_yaw_rad;
  feet_from_boxes_ = false;  // the tracker gives the pillars at their base
  t_ns_ = r.t_ns;
}

void GateOutput::update_paper(const ScanResult& r) {
  const Gate& gate = r.gate;
  if (!gate.found) {
    // A gate does not vanish because one scan lacked it; after a second it has.
    if (state_ != mavlink::GateState::kNone && r.t_ns - t_ns_ > 1'000'000'000) {
      state_ = mavlink::GateState::kNone;
    }
    return;
  }
  track(gate.center_ned);
  left_id_ = gate.best.left_id;
  right_id_ = gate.best.right_id;
  left_ned_ = gate.best.left_ned;
  right_ned_ = gate.best.right_ned;
  center_ned_ = gate.center_ned;
  normal_ne_ = gate.passage_ne;
  width_m_ = gate.width_m;
  hits_ = gate.best.hits;
  waypoint_ned_ = slant::reported_gate(r, slant::GateMethod::kPaper).waypoint_ned;
  approach_yaw_rad_ = std::atan2(gate.passage_ne.y(), gate.passage_ne.x());
  feet_from_boxes_ = true;
  t_ns_ = r.t_ns;
  ++seen_in_row_;
  if (state_ == mavlink::GateState::kTentative && seen_in_row_ >= config_.confirm_scans) {
    state_ = mavlink::GateState::kConfirmed;
  }
  // Passed: the aircraft crossed the pillar line between the pillars.
  const Eigen::Vector2d rel = r.pose.p_ned.head<2>() - gate.center_ned.head<2>();
  const double along = rel.dot(gate.passage_ne);
  const Eigen::Vector2d across_dir(-gate.passage_ne.y(), gate.passage_ne.x());
  const double across = rel.dot(across_dir);
  if (have_along_ && last_along_m_ < 0.0 && along >= 0.0 && std::abs(across) < gate.width_m / 2 &&
      state_ == mavlink::GateState::kConfirmed) {
    state_ = mavlink::GateState::kPassed;
  }
  last_along_m_ = along;
  have_along_ = true;
}

mavlink::Gate GateOutput::message(const BoxMerger& boxes) const {
  mavlink::Gate m;
  m.time_usec = boot_us(t_ns_);
  m.id = track_id_;
  m.state = state_;
  if (state_ == mavlink::GateState::kNone) return m;
  double left_d = left_ned_.z(), right_d = right_ned_.z();
  if (feet_from_boxes_) {
    // The paper's pillars are box centroids: their feet are the boxes' bottoms.
    for (int i = 0; i < boxes.size(); ++i) {
      if (boxes[i].id == left_id_) left_d = boxes[i].max_ned.z();
      if (boxes[i].id == right_id_) right_d = boxes[i].max_ned.z();
    }
  }
  const auto f = [](double v) { return static_cast<float>(v); };
  m.left_ned = {f(left_ned_.x()), f(left_ned_.y()), f(left_d)};
  m.right_ned = {f(right_ned_.x()), f(right_ned_.y()), f(right_d)};
  m.center_ned = {f(center_ned_.x()), f(center_ned_.y()), f(center_ned_.z())};
  m.normal_ne = {f(normal_ne_.x()), f(normal_ne_.y())};
  m.width_m = f(width_m_);
  m.hits = static_cast<std::uint32_t>(std::max(0, hits_));
  const double full = std::max(1, config_.full_confidence_hits);
  m.confidence = f(std::min(1.0, static_cast<double>(std::max(0, hits_)) / full));
  m.waypoint_ned = {f(waypoint_ned_.x()), f(waypoint_ned_.y()), f(waypoint_ned_.z())};
  m.approach_yaw_rad = f(approach_yaw_rad_);
  return m;
}

}  // namespace slant::daemon
