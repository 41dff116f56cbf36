#include "slant/sim/simulator.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "slant/geometry.hpp"

namespace slant::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kRadToDeg = 180.0 / kPi;
constexpr std::uint64_t kRangeStream = 1;
constexpr std::uint64_t kNavStream = 2;
constexpr std::uint64_t kEffectStream = 3;
constexpr std::uint64_t kNavJitterStream = 4;
constexpr std::uint64_t kUsbStream = 5;
// A beam straddles a depth edge when its two edges meet different surfaces
// this far apart in range (less is the same surface, for the range it gives).
constexpr double kMixedMinGap_m = 0.10;
// A mixed return within this of one of the two surfaces is, for the truth, a
// (noisy) return of that surface; farther from both it is labelled kHitMixed.
constexpr double kMixedTruthOffset_m = 0.20;
// The return model: signal = reflectivity * |cos incidence| * (10 m / range)^2,
// the ME intensity this many counts per unit of signal (UTM-30LX: a few
// thousand for a white wall at 10 m).
constexpr double kSignalRange_m = 10.0;
constexpr double kIntensityPerSignal = 4000.0;
constexpr double kMaxIntensity = 262143.0;  // 18 bits (three SCIP characters)
constexpr double kMinGrassSine = 0.02;      // grazing rays see at most 50 canopy heights of grass
constexpr int kRearCentreSteps = 180;  // rear centre is 45 deg = 180 steps before step 0
constexpr std::uint32_t kCounterMask = 0xFFFFFF;
// Within a sweep the attitude is interpolated (normalised lerp of quaternions)
// unless it turns by more than this, e.g. at a waypoint where the heading jumps.
constexpr double kMaxInterpolatedTurn_rad = 0.5 * kDegToRad;

Eigen::Quaterniond attitude_quaternion(double roll, double pitch, double yaw) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
}

// A uniform draw in (0, 1] that depends only on (seed, stream, index).
double hashed_uniform(std::uint64_t seed, std::uint64_t stream, std::int64_t index) {
  std::uint64_t z = seed ^ (stream * 0xD1B54A32D192ED03ULL) ^
                    (static_cast<std::uint64_t>(index) * 0x9E3779B97F4A7C15ULL);
  for (int i = 0; i < 2; ++i) {  // splitmix64 finaliser, twice
    z ^= z >> 30;
    z *= 0xBF58476D1CE4E5B9ULL;
    z ^= z >> 27;
    z *= 0x94D049BB133111EBULL;
    z ^= z >> 31;
  }
  return (static_cast<double>(z >> 11) + 1.0) * 0x1.0p-53;
}

double wrap_pi(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0.0) a += 2.0 * kPi;
  return a - kPi;
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

}  // namespace

Simulator::Simulator(const Scenario& s)
    : scenario_((validate_scenario(s), s)),  // check before anything is built from it
      world_(scenario_),
      trajectory_(scenario_.flight, scenario_.duration_s),
      range_rng_(scenario_.seed, kRangeStream),
      nav_rng_(scenario_.seed, kNavStream),
      effect_rng_(scenario_.seed, kEffectStream),
      nav_jitter_rng_(scenario_.seed, kNavJitterStream) {
  const SensorSpec& sn = scenario_.sensor;
  turn_period_s_ = 1.0 / (sn.rate_hz * (1.0 + sn.clock_drift_ppm * 1e-6));
  latency_ns_ = std::llround(scenario_.nav.latency_s * 1e9);
  end_ns_ = kFlightStartNs + std::llround(trajectory_.end_s() * 1e9);

  const double kappa = scenario_.mount.kappa_deg * kDegToRad;
  const double lateral_sign = scenario_.mount.upside_down ? 1.0 : -1.0;
  for (int k = 0; k < slant::kMaxSteps; ++k) {
    const double alpha = (k - slant::kFrontStep) * (2.0 * kPi / slant::kStepsPerTurn);
    ray_body_[static_cast<std::size_t>(k)] =
        Eigen::Vector3d(std::cos(alpha) * std::cos(kappa), lateral_sign * std::sin(alpha),
                        std::cos(alpha) * std::sin(kappa));
    const double half_beam = 0.5 * sn.beam_width_deg * kDegToRad;
    const double lo = alpha - half_beam, hi = alpha + half_beam;
    ray_lo_body_[static_cast<std::size_t>(k)] =
        Eigen::Vector3d(std::cos(lo) * std::cos(kappa), lateral_sign * std::sin(lo), std::cos(lo) * std::sin(kappa));
    ray_hi_body_[static_cast<std::size_t>(k)] =
        Eigen::Vector3d(std::cos(hi) * std::cos(kappa), lateral_sign * std::sin(hi), std::cos(hi) * std::sin(kappa));
  }
  mirror_offset_body_.fill(Eigen::Vector3d::Zero());
  const slant::Mirror mirror = mount_of(scenario_.mount).mirror;
  if (mirror.present()) {
    const slant::MirrorPlane plane(mirror, ray_body_[static_cast<std::size_t>((mirror.first_step + mirror.last_step) / 2)]);
    for (int k = mirror.first_step; k <= mirror.last_step; ++k) {
      const auto ks = static_cast<std::size_t>(k);
      double path_m = 0.0, edge_m = 0.0;
      Eigen::Vector3d out;
      if (!plane.deflect(ray_body_[ks], out, path_m)) continue;
      mirror_offset_body_[ks] = path_m * ray_body_[ks];
      mirror_path_m_[ks] = path_m;
      ray_body_[ks] = out;
      // The beam's edges turn on the same plane (their slightly other path is left out).
      if (plane.deflect(ray_lo_body_[ks], out, edge_m)) ray_lo_body_[ks] = out;
      if (plane.deflect(ray_hi_body_[ks], out, edge_m)) ray_hi_body_[ks] = out;
    }
  }
  const auto& arm = scenario_.mount.lever_arm_m;
  lever_arm_body_ = Eigen::Vector3d(arm[0], arm[1], arm[2]);
  active_.reserve(world_.primitives().size());
  object_hits_.assign(world_.primitives().size(), 0);

  // Whole sweeps only: a scan counts if its last step is measured before the end.
  const double sweep_s = (sn.last_step + 1) * turn_period_s_ / slant::kStepsPerTurn;
  const double usable_s = trajectory_.end_s() - sweep_s;
  scan_total_ = usable_s < 0.0 ? 0 : static_cast<std::int64_t>(std::floor(usable_s / turn_period_s_)) + 1;
  while (scan_total_ > 0 &&
         scan_step0_ns(scan_total_ - 1) + std::llround(sweep_s * 1e9) > end_ns_)
    --scan_total_;
  const double nav_period_ms = 1000.0 / scenario_.nav.rate_hz;
  nav_total_ = static_cast<std::int64_t>(std::floor(trajectory_.end_s() * 1000.0 / nav_period_ms)) + 1;
  while (nav_total_ > 0 && nav_valid_ns(nav_total_ - 1) > end_ns_) --nav_total_;
}

std::uint32_t Simulator::sensor_time_at(std::int64_t t_ns) const {
  const std::int64_t drift_ns =
      std::llround(static_cast<double>(t_ns) * scenario_.sensor.clock_drift_ppm * 1e-6);
  const std::int64_t ms = kSensorTimeAtZeroMs + floor_div(t_ns + drift_ns, 1'000'000);
  return static_cast<std::uint32_t>(ms) & kCounterMask;
}

std::int64_t Simulator::scan_step0_ns(std::int64_t index) const {
  return kFlightStartNs + std::llround(static_cast<double>(index) * turn_period_s_ * 1e9);
}

std::int64_t Simulator::scan_last_byte_ns(std::int64_t index) const {
  const double sweep_s =
      (scenario_.sensor.last_step + 1) * turn_period_s_ / slant::kStepsPerTurn;
  return scan_step0_ns(index) + std::llround(sweep_s * 1e9) + kTransferNs + usb_delay_ns(index);
}

std::int64_t Simulator::usb_delay_ns(std::int64_t index) const {
  const double mean_ms = scenario_.sensor.usb_jitter_ms;
  if (mean_ms <= 0.0) return 0;
  const double u = hashed_uniform(scenario_.seed, kUsbStream, index);
  return std::llround(-std::log(u) * mean_ms * 1e6);
}

void Simulator::scanner_vibration(double t_s, double& roll_rad, double& pitch_rad) const {
  const double a = scenario_.mount.vibration_deg * kDegToRad;
  const double w = 2.0 * kPi * scenario_.mount.vibration_hz;
  roll_rad = a * std::sin(w * t_s);
  pitch_rad = a * std::cos(w * t_s);  // a quarter turn apart: the scanner wobbles on a cone
}

std::int64_t Simulator::nav_valid_ns(std::int64_t index) const {
  // Whole milliseconds, so that time_boot_ms states the validity time exactly.
  const std::int64_t ms = std::llround(static_cast<double>(index) * 1000.0 / scenario_.nav.rate_hz);
  return kFlightStartNs + ms * 1'000'000;
}

std::int64_t Simulator::nav_arrival_ns(std::int64_t index) const {
  return nav_valid_ns(index) + latency_ns_;
}

bool Simulator::next(Event& kind, SimScan& scan, SimNav& nav) {
  const bool scan_left = next_scan_ < scan_total_;
  const bool nav_left = next_nav_ < nav_total_;
  if (!scan_left && !nav_left) return false;
  if (scan_left && (!nav_left || scan_last_byte_ns(next_scan_) < nav_arrival_ns(next_nav_))) {
    kind = Event::kScan;
    make_scan(next_scan_++, scan);
  } else {
    kind = Event::kNav;
    make_nav(next_nav_++, nav);
  }
  return true;
}

void Simulator::make_scan(std::int64_t index, SimScan& out) {
  const SensorSpec& sn = scenario_.sensor;
  const std::int64_t t0_ns = scan_step0_ns(index);
  out.t_step0_ns = t0_ns;
  out.t_last_byte_ns = scan_last_byte_ns(index);
  std::int64_t t_ref_ns = t0_ns;
  if (sn.timestamp_at == TimestampAt::kRear)
    t_ref_ns -= std::llround(kRearCentreSteps * turn_period_s_ / slant::kStepsPerTurn * 1e9);
  out.sensor_time_ms = sensor_time_at(t_ref_ns);

  const double t0_s = static_cast<double>(t0_ns - kFlightStartNs) * 1e-9;
  const double step_s = turn_period_s_ / slant::kStepsPerTurn;
  auto step_time = [&](int step) { return t0_s + step * step_s; };

  // Truth at the middle of the measured steps.
  const TruePose mid = trajectory_.at(step_time((sn.first_step + sn.last_step) / 2));
  out.truth = TruthPose{mid.p_ned.x(),
                        mid.p_ned.y(),
                        mid.p_ned.z(),
                        mid.roll_rad * kRadToDeg,
                        mid.pitch_rad * kRadToDeg,
                        mid.yaw_rad * kRadToDeg,
                        world_.height_above_ground_m(mid.p_ned)};

  // Only objects that can be reached during this sweep take part.
  const double sweep_m = scenario_.flight.speed_mps * (sn.last_step + 1) * step_s;
  const double t_max_m = sn.max_range_m + 4.0 * sn.range_sigma_m + 0.01;
  world_.select_near(mid.p_ned, t_max_m + sweep_m + lever_arm_body_.norm() + 0.5, active_);
  const int* active = active_.data();
  const int active_count = static_cast<int>(active_.size());

  double r0, p0, y0, r1, p1, y1;
  trajectory_.attitude(step_time(sn.first_step), r0, p0, y0);
  trajectory_.attitude(step_time(sn.last_step), r1, p1, y1);
  const Eigen::Quaterniond q_first = attitude_quaternion(r0, p0, y0);
  Eigen::Quaterniond q_last = attitude_quaternion(r1, p1, y1);
  if (q_first.dot(q_last) < 0.0) q_last.coeffs() = -q_last.coeffs();
  const bool interpolate = q_first.angularDistance(q_last) <= kMaxInterpolatedTurn_rad;
  const double span = std::max(1, sn.last_step - sn.first_step);

  const double min_range_mm = sn.min_range_m * 1000.0;
  const double max_range_mm = sn.max_range_m * 1000.0;
  const std::uint32_t no_object = static_cast<std::uint32_t>(slant::RangeCode::kNoObject);
  const std::uint32_t too_near = static_cast<std::uint32_t>(slant::RangeCode::kTooNear);
  std::fill(out.range_mm.begin(), out.range_mm.end(), no_object);
  std::fill(out.hit.begin(), out.hit.end(), World::kHitNothing);
  std::fill(out.last_range_mm.begin(), out.last_range_mm.end(), no_object);
  std::fill(out.last_hit.begin(), out.last_hit.end(), World::kHitNothing);

  std::fill(out.intensity.begin(), out.intensity.end(), 0u);
  const bool vibrate = scenario_.mount.vibration_deg > 0.0;
  const GroundSpec& gs = scenario_.ground;

  for (int k = sn.first_step; k <= sn.last_step; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const double t_s = step_time(k);
    Eigen::Quaterniond q;
    if (interpolate) {
      const double w = (k - sn.first_step) / span;
      q.coeffs() = (1.0 - w) * q_first.coeffs() + w * q_last.coeffs();
      q.normalize();
    } else {
      double r, p, y;
      trajectory_.attitude(t_s, r, p, y);
      q = attitude_quaternion(r, p, y);
    }
    const Eigen::Matrix3d R_ned_body = q.toRotationMatrix();
    const Eigen::Vector3d scanner = trajectory_.position(t_s) + R_ned_body * lever_arm_body_;
    Eigen::Matrix3d R_ray = R_ned_body;  // the scanner, vibrating on the body
    if (vibrate) {
      double vr, vp;
      scanner_vibration(t_s, vr, vp);
      R_ray = R_ned_body * (Eigen::AngleAxisd(vp, Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(vr, Eigen::Vector3d::UnitX())).toRotationMatrix();
    }
    const Eigen::Vector3d dir = R_ray * ray_body_[ks];
    const Eigen::Vector3d origin = scanner + R_ray * mirror_offset_body_[ks];
    int hit = World::kHitNothing;
    double dist_m = world_.cast(origin, dir, t_max_m, active, active_count, &hit);

    // A beam whose edges meet two different surfaces at a depth edge returns,
    // now and then, a range between them (the veil around pillars and flags).
    bool mixed = false;
    double last_m = kNoHit;  // a farther echo of the same beam, if any
    int last_hit = World::kHitNothing;
    if (dist_m != kNoHit && sn.mixed_pixel_prob > 0.0) {
      int hit_lo = World::kHitNothing, hit_hi = World::kHitNothing;
      const double d_lo = world_.cast(origin, R_ray * ray_lo_body_[ks], t_max_m, active, active_count, &hit_lo);
      const double d_hi = world_.cast(origin, R_ray * ray_hi_body_[ks], t_max_m, active, active_count, &hit_hi);
      // A wire fills too little of the beam to pull its range; it returns
      // itself, when the beam's edge meets it, as often as it fills the footprint.
      auto is_wire = [&](int h) {
        return h >= 0 && world_.primitives()[static_cast<std::size_t>(h)].kind == ObjectKind::kWire;
      };
      const bool wire = is_wire(hit_lo) || is_wire(hit_hi);
      if (wire && !is_wire(hit)) {
        const int w = is_wire(hit_lo) && (!is_wire(hit_hi) || d_lo < d_hi) ? hit_lo : hit_hi;
        const double d_w = w == hit_lo ? d_lo : d_hi;
        const double fill = 2.0 * world_.primitives()[static_cast<std::size_t>(w)].radius /
                            (std::max(d_w, 0.1) * sn.beam_width_deg * kDegToRad);
        if (d_w < dist_m && effect_rng_.uniform() < std::min(1.0, 2.0 * fill)) {
          last_m = dist_m;  // the rest of the beam goes on to what is behind
          last_hit = hit;
          dist_m = d_w;
          hit = w;
        }
      }
      if (d_lo != kNoHit && d_hi != kNoHit && hit_lo != hit_hi && !wire &&
          std::abs(d_lo - d_hi) > kMixedMinGap_m && effect_rng_.uniform() < sn.mixed_pixel_prob) {
        const double near_m = std::min(d_lo, d_hi), far_m = std::max(d_lo, d_hi);
        dist_m = near_m + (0.1 + 0.8 * effect_rng_.uniform()) * (far_m - near_m);
        last_m = far_m;
        last_hit = d_lo < d_hi ? hit_hi : hit_lo;
        mixed = dist_m - near_m > kMixedTruthOffset_m && far_m - dist_m > kMixedTruthOffset_m;
        if (!mixed) hit = dist_m - near_m < far_m - dist_m ? (d_lo < d_hi ? hit_lo : hit_hi) : (d_lo < d_hi ? hit_hi : hit_lo);
      }
    }
    // Grass over the soil: the beam is stopped somewhere in the canopy it
    // crosses, or reaches the soil (the truth height is to the soil).
    if (dist_m != kNoHit && !mixed && hit == World::kHitGround && gs.grass_height_m > 0.0) {
      const Eigen::Vector3d soil = origin + dist_m * dir;
      const double sine = std::max(kMinGrassSine, std::abs(dir.dot(world_.normal_at(hit, soil))));
      const double path_m = gs.grass_height_m / sine;
      const double depth_m = -std::log(1.0 - effect_rng_.uniform()) / gs.grass_density_per_m;
      if (depth_m < path_m) {
        last_m = dist_m;  // the soil
        last_hit = World::kHitGround;
        dist_m = std::max(0.0, dist_m - (path_m - depth_m));
      }
    }
    // Return probability from range, incidence and reflectivity.
    bool lost = false;
    double signal = 0.0;
    if (dist_m != kNoHit && sn.detection_threshold > 0.0) {
      double cos_inc = 0.5, refl = 0.5 * world_.reflectivity(hit);  // a mixed pixel: half the beam
      if (!mixed) {
        cos_inc = std::abs(dir.dot(world_.normal_at(hit, origin + dist_m * dir)));
        refl = world_.reflectivity(hit);
      }
      const double r = std::max(dist_m, 1.0);
      signal = refl * cos_inc * (kSignalRange_m / r) * (kSignalRange_m / r);
      lost = effect_rng_.uniform() >= 1.0 - std::exp(-signal / sn.detection_threshold);
    }
    std::uint32_t value = no_object;
    std::uint32_t last_value = no_object;
    out.last_hit[ks] = World::kHitNothing;
    if (dist_m != kNoHit) {
      const bool dropped = sn.dropout > 0.0 && range_rng_.uniform() < sn.dropout;
      const double noisy_mm = (mirror_path_m_[ks] + dist_m + sn.range_bias_m + sn.range_sigma_m * range_rng_.normal()) * 1000.0;
      const double mm = std::nearbyint(noisy_mm);
      if (dropped || lost || mm > max_range_mm) value = no_object;
      else if (mm < min_range_mm || mm <= 5.0) value = too_near;  // 1..5 are codes
      else value = static_cast<std::uint32_t>(mm);
      if (value > too_near && hit >= 0 && !mixed) ++object_hits_[static_cast<std::size_t>(hit)];
      if (value > too_near) out.hit[ks] = mixed ? World::kHitMixed : hit;
      if (value > too_near && sn.detection_threshold > 0.0)
        out.intensity[ks] = static_cast<std::uint32_t>(std::min(kMaxIntensity, std::round(kIntensityPerSignal * signal)));
      last_value = value;
      out.last_hit[ks] = out.hit[ks];
      if (value > too_near && last_m != kNoHit && last_m > dist_m) {
        const double last_mm = std::nearbyint(noisy_mm + (last_m - dist_m) * 1000.0);
        if (last_mm <= max_range_mm) {
          last_value = static_cast<std::uint32_t>(last_mm);
          out.last_hit[ks] = last_hit;
        }
      }
    }
    // Dust, debris, rain: a short return from nothing that is there.
    if (sn.spurious_rate > 0.0 && effect_rng_.uniform() < sn.spurious_rate) {
      const double r_m = 0.1 + effect_rng_.uniform() * (sn.spurious_max_range_m - 0.1);
      value = std::max<std::uint32_t>(static_cast<std::uint32_t>(std::lround(r_m * 1000.0)), too_near + 4);
      out.hit[ks] = World::kHitSpurious;
      if (last_value <= too_near) {  // nothing behind it: its own last echo
        last_value = value;
        out.last_hit[ks] = World::kHitSpurious;
      }
      if (sn.detection_threshold > 0.0) out.intensity[ks] = static_cast<std::uint32_t>(50.0 + 200.0 * effect_rng_.uniform());
    }
    // The sensor's own code for a step it could not measure.
    if (sn.error_code_rate > 0.0 && effect_rng_.uniform() < sn.error_code_rate) {
      value = static_cast<std::uint32_t>(slant::RangeCode::kMeasurementError);
      last_value = value;
      out.hit[ks] = World::kHitNothing;
      out.last_hit[ks] = World::kHitNothing;
      out.intensity[ks] = 0;
    }
    out.range_mm[ks] = value;
    out.last_range_mm[ks] = last_value;
  }
}

void Simulator::make_nav(std::int64_t index, SimNav& out) {
  const NavSpec& n = scenario_.nav;
  const std::int64_t t_valid_ns = nav_valid_ns(index);
  out.t_arrival_ns = t_valid_ns + latency_ns_;
  out.time_boot_ms = static_cast<std::uint32_t>(t_valid_ns / 1'000'000);
  const double t_flight_s = static_cast<double>(t_valid_ns - kFlightStartNs) * 1e-9;
  TruePose pose = trajectory_.at(t_flight_s);
  if (n.attitude_latency_s > 0.0)  // the attitude sent is older than its stamp says
    trajectory_.attitude(t_flight_s - n.attitude_latency_s, pose.roll_rad, pose.pitch_rad, pose.yaw_rad);
  if (n.time_jitter_ms > 0.0) {
    const double ms = static_cast<double>(t_valid_ns) * 1e-6 + n.time_jitter_ms * nav_jitter_rng_.normal();
    out.time_boot_ms = static_cast<std::uint32_t>(std::max(0.0, std::nearbyint(ms)));
  }
  // Always six draws, so the stream stays aligned whatever the sigmas are.
  const double att_sigma = n.attitude_sigma_deg * kDegToRad;
  const double roll_noise = att_sigma * nav_rng_.normal();
  const double pitch_noise = att_sigma * nav_rng_.normal();
  const double yaw_noise = att_sigma * nav_rng_.normal();
  Eigen::Vector3d p_noise;
  for (int i = 0; i < 3; ++i) p_noise[i] = n.position_sigma_m * nav_rng_.normal();
  out.roll_rad = pose.roll_rad + roll_noise + n.attitude_bias_deg[0] * kDegToRad;
  out.pitch_rad = pose.pitch_rad + pitch_noise + n.attitude_bias_deg[1] * kDegToRad;
  out.yaw_rad = wrap_pi(pose.yaw_rad + yaw_noise + n.attitude_bias_deg[2] * kDegToRad);
  out.p_ned = pose.p_ned + p_noise;
  out.v_ned = pose.v_ned;
  out.rates_frd_rad_s = pose.rates_frd_rad_s;
}

}  // namespace slant::sim
