#include "slant/calibrate/report.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace slant::calibrate {

namespace {

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
  va_list args, again;
  va_start(args, fmt);
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, fmt, args);
  va_end(args);
  std::string out(n > 0 ? static_cast<std::size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(out.data(), out.size() + 1, fmt, again);
  va_end(again);
  return out;
}

// Correlation from which two parameters count as twins the flight cannot tell apart.
constexpr double kTwinCorrelation = 0.95;

double deg(double rad) { return rad * kRadToDeg; }
// A slope d(down)/d(horizontal) as the angle the ground rises by.
double rise_deg(double slope) { return deg(std::atan(-slope)); }

const char* param_words(Param p) {
  switch (p) {
    case Param::kKappa: return "kappa";
    case Param::kRoll: return "the mount roll";
    case Param::kLeverZ: return "the lever arm's z";
    case Param::kGroundD: return "the ground's height";
    case Param::kSlopeN: return "the ground's slope toward north";
    case Param::kSlopeE: return "the ground's slope toward east";
  }
  return "?";
}

// The uncertainty of something the flight does not determine: no false digits.
std::string loose(double v) { return v >= 10.0 ? format("%.0f", v) : format("%.2f", v); }

std::string vec3(const Eigen::Vector3d& v) {
  return format("[%.3f, %.3f, %.3f]", v.x(), v.y(), v.z());
}

}  // namespace

std::string why_not_observable(Param p, const EstimateResult& e) {
  const ParamResult& r = e[p];
  const double c = std::abs(r.correlation);
  const Param twin = r.entangled_with;
  const bool slope_twin = twin == Param::kSlopeN || twin == Param::kSlopeE;
  // Not a twin of another parameter: the returns scatter too much about the plane.
  if (c < kTwinCorrelation && p != Param::kSlopeN && p != Param::kSlopeE)
    return format(
        "the returns scatter too much about one ground plane for it (residual %.3f m rms; its "
        "strongest correlation, with %s, is only %.2f): the ground may not be flat or level "
        "(see --ground), or the navigation is noisy",
        e.residual_rms_m, param_words(twin), c);
  switch (p) {
    case Param::kLeverZ:
      return format(
          "a vertical offset of the scanner shows only through the cosine of the tilt, and the "
          "tilt stayed within %.1f deg, so it looks like a shift of %s (correlation %.3f); it "
          "needs tilts of tens of degrees over flat ground",
          deg(e.max_tilt_rad), param_words(twin), c);
    case Param::kKappa:
      if (slope_twin)
        return format(
            "it cannot be told apart from %s on this flight (correlation %.3f): fly at several "
            "heights, or use --ground level over level ground",
            param_words(twin), c);
      return format(
          "height and pitch hardly changed (height %.1f to %.1f m, pitch %.1f to %.1f deg), so a "
          "kappa error looks like a shift of %s (correlation %.3f): fly over the flat ground at "
          "several heights or with pitch changes",
          e.height_min_m, e.height_max_m, deg(e.pitch_min_rad), deg(e.pitch_max_rad),
          param_words(twin), c);
    case Param::kRoll:
      if (slope_twin)
        return format(
            "on one straight line a mount roll looks like %s (correlation %.3f): fly the line "
            "both ways or a parallel line, or use --ground level over level ground",
            param_words(twin), c);
      break;
    case Param::kSlopeN:
    case Param::kSlopeE:
      return format(
          "this flight cannot tell it from %s (correlation %.3f), so the ground is taken as level "
          "that way; if the field slopes, %s is off by that slope (fly the line both ways or a "
          "parallel line to estimate it)",
          param_words(twin), c, param_words(twin));
    case Param::kGroundD:
      break;
  }
  return format("its effect on the ground returns is that of %s (correlation %.3f)",
                param_words(twin), c);
}

std::string format_report(const ReportInput& in) {
  const EstimateResult& e = *in.estimate;
  const RayCounters& c = *in.counters;
  const Mount& cfg = in.configured->pipeline.mount;
  std::string o;

  // What went in.
  o += format("# slant-calibrate %s: %lld of %llu scans used", in.log_name.c_str(),
              static_cast<long long>(e.scans), static_cast<unsigned long long>(c.scans));
  const auto skipped = [&](std::uint64_t n, const char* why) {
    if (n) o += format(", %llu %s", static_cast<unsigned long long>(n), why);
  };
  skipped(c.scans_without_nav, "without navigation");
  skipped(c.scans_turning, "turning within the sweep");
  skipped(c.scans_without_returns, "without ground returns");
  if (c.scans_thinned)
    o += format(", %llu thinned out (every %d. kept)",
                static_cast<unsigned long long>(c.scans_thinned), c.scan_stride);
  o += "\n";
  o += format("# %zu returns, %zu of them on the ground plane, residual %.3f m rms\n", e.rays,
              e.rays_used, e.residual_rms_m);
  const ParamResult& k = e[Param::kKappa];
  o += format("# uncertainties (1 sigma) from the scatter of %d blocks of %d scans", e.blocks,
              in.options->scans_per_block);
  if (k.state == ParamState::kEstimated && k.sigma_per_ray > 0.0)
    o += format(" (the navigation's attitude error is common to a scan: kappa's is %.1f times "
                "the per-ray figure)",
                k.sigma / k.sigma_per_ray);
  o += "\n";
  o += format("# flight: height %.1f to %.1f m above the fitted ground, pitch %.1f to %.1f deg, "
              "tilt up to %.1f deg\n",
              e.height_min_m, e.height_max_m, deg(e.pitch_min_rad), deg(e.pitch_max_rad),
              deg(e.max_tilt_rad));
  if (!e.converged)
    o += format("# warning: the fit did not settle in %d iterations\n", e.iterations);
  o += "# configured mount from " + in.mount_source + "\n";

  // The ground plane (a nuisance, but it says what was assumed).
  const ParamResult& d0 = e[Param::kGroundD];
  o += format("# ground: plane at d = %.3f m (±%.3f) at n %.1f, e %.1f", d0.value, d0.sigma,
              e.n_ref, e.e_ref);
  for (Param s : {Param::kSlopeN, Param::kSlopeE}) {
    const ParamResult& r = e[s];
    const char* toward = s == Param::kSlopeN ? "north" : "east";
    if (r.state == ParamState::kEstimated)
      o += format(", rising %.3f deg (±%.3f) toward %s", rise_deg(r.value), deg(r.sigma), toward);
    else if (r.state == ParamState::kNotRequested)
      o += format(", level toward %s (--ground level)", toward);
    else
      o += format(", level toward %s (assumed)", toward);
  }
  o += "\n";
  for (Param s : {Param::kSlopeN, Param::kSlopeE}) {
    if (e[s].state == ParamState::kAssumedLevel)
      o += std::string("#   ") + param_words(s) + ": " + why_not_observable(s, e) + "\n";
  }

  // The table: estimates, and what the configured mount has beyond the
  // defaults (so that a configuration that takes its mount from the recording
  // loses nothing when this table is pasted in).
  o += "# set these keys in the [mount] table of the configuration\n";
  o += "[mount]\n";
  if (k.state == ParamState::kEstimated) {
    o += format("kappa_deg = %.3f  # ±%.3f, configured %.3f\n", deg(k.value), deg(k.sigma),
                deg(cfg.kappa_rad));
  } else {
    o += format("# kappa_deg left out: not observable in this flight (±%s deg): %s; "
                "keep the configured %.3f\n",
                loose(deg(k.sigma)).c_str(), why_not_observable(Param::kKappa, e).c_str(),
                deg(cfg.kappa_rad));
  }
  const ParamResult& r = e[Param::kRoll];
  if (r.state == ParamState::kEstimated) {
    o += format("roll_deg = %.3f  # ±%.3f, configured %.3f", deg(r.value), deg(r.sigma),
                deg(cfg.roll_rad));
    const bool n_level = e[Param::kSlopeN].state != ParamState::kEstimated;
    const bool e_level = e[Param::kSlopeE].state != ParamState::kEstimated;
    if (n_level && e_level) o += "; assumes level ground";
    else if (e_level) o += "; assumes no cross slope";
    o += "\n";
  } else {
    o += format("# roll_deg left out: not observable in this flight (±%s deg): %s; "
                "keep the configured %.3f\n",
                loose(deg(r.sigma)).c_str(), why_not_observable(Param::kRoll, e).c_str(),
                deg(cfg.roll_rad));
  }
  const ParamResult& lz = e[Param::kLeverZ];
  const bool arm_configured = !cfg.lever_arm_body.isZero(0.0);
  if (lz.state == ParamState::kEstimated) {
    Eigen::Vector3d arm = cfg.lever_arm_body;
    arm.z() = lz.value;
    o += format("lever_arm_m = %s  # z ±%.3f, configured %s (x and y as configured)\n",
                vec3(arm).c_str(), lz.sigma, vec3(cfg.lever_arm_body).c_str());
  } else {
    if (arm_configured)
      o += format("lever_arm_m = %s  # as configured\n", vec3(cfg.lever_arm_body).c_str());
    if (lz.state == ParamState::kNotObservable)
      o += format("# lever_arm_m z not estimated: not observable in this flight (±%s m): %s; "
                  "keep the configured %.3f\n",
                  loose(lz.sigma).c_str(), why_not_observable(Param::kLeverZ, e).c_str(),
                  cfg.lever_arm_body.z());
  }
  if (cfg.upside_down) o += "upside_down = true  # as configured\n";
  if (cfg.mirror.present()) {
    const Mirror& m = cfg.mirror;
    o += format("mirror_steps = [%d, %d]  # as configured\n", m.first_step, m.last_step);
    const MirrorEstimate* me = in.mirror && in.mirror->ok ? in.mirror : nullptr;
    if (!me) {
      o += format("mirror_range_m = %.4f  # as configured: not estimated (%s)\n", m.range_m,
                  in.mirror ? in.mirror->message.c_str() : "not asked");
      o += format("mirror_tilt_deg = [%.3f, %.3f]  # as configured\n", deg(m.tilt_forward_rad),
                  deg(m.tilt_right_rad));
    } else {
      if (me->range_m.estimated)
        o += format("mirror_range_m = %.4f  # ±%.4f, configured %.4f (%zu of %zu returns by way of the mirror, "
                    "residual %.3f m rms)\n",
                    me->range_m.value, me->range_m.sigma, m.range_m, me->rays_used, me->rays, me->residual_rms_m);
      else
        o += format("mirror_range_m = %.4f  # as configured: not observable in this flight (±%s m): the mirror's "
                    "returns scatter too much about the ground plane (residual %.3f m rms)\n",
                    m.range_m, loose(me->range_m.sigma).c_str(), me->residual_rms_m);
      const bool tilts = me->tilt_forward_rad.estimated && me->tilt_right_rad.estimated;
      if (tilts)
        o += format("mirror_tilt_deg = [%.3f, %.3f]  # ±%.3f, ±%.3f, configured [%.3f, %.3f]\n",
                    deg(me->tilt_forward_rad.value), deg(me->tilt_right_rad.value), deg(me->tilt_forward_rad.sigma),
                    deg(me->tilt_right_rad.sigma), deg(m.tilt_forward_rad), deg(m.tilt_right_rad));
      else
        o += format("mirror_tilt_deg = [%.3f, %.3f]  # as configured: not observable in this flight (±%s, ±%s deg): "
                    "a vertical ray's length changes with its tilt only to second order, and the tilt stayed "
                    "within %.1f deg; fly over the flat ground with more pitch and roll sway\n",
                    deg(m.tilt_forward_rad), deg(m.tilt_right_rad), loose(deg(me->tilt_forward_rad.sigma)).c_str(),
                    loose(deg(me->tilt_right_rad.sigma)).c_str(), deg(e.max_tilt_rad));
    }
  }

  // The navigation's time offset, in the table of the key that applies it.
  if (in.offset) {
    const OffsetResult& t = *in.offset;
    const double configured_ms = in.configured->pipeline.nav_time_offset_ms;
    std::string curve;
    for (std::size_t i = 0; i < t.offsets_ms.size(); ++i)
      curve += format("%s%.0f:%.5f", i ? " " : "", t.offsets_ms[i], t.scores_m2[i]);
    o += format("# navigation time offset: mean clipped squared ground residual [m^2] by "
                "offset [ms]: %s\n",
                curve.c_str());
    o += "# set this key in the [pipeline] table of the configuration\n";
    o += "[pipeline]\n";
    if (t.observable)
      o += format("nav_time_offset_ms = %.2f  # ±%.2f, configured %.2f\n", t.value_ms, t.sigma_ms,
                  configured_ms);
    else
      o += format("# nav_time_offset_ms left out: not observable in this flight (±%s ms): %s; "
                  "keep the configured %.2f\n",
                  loose(t.sigma_ms).c_str(), t.why_not.c_str(), configured_ms);
  }
  return o;
}

}  // namespace slant::calibrate
