#include "slant/calibrate/time_offset.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace slant::calibrate {

namespace {

struct Vertex {
  double x = 0.0;
  bool interior = false;  // a minimum between two higher candidates
};

// The vertex of the parabola through the lowest candidate and its neighbours.
Vertex vertex(const std::vector<double>& xs, const std::vector<double>& f, double h) {
  const std::size_t n = f.size();
  const std::size_t b =
      static_cast<std::size_t>(std::min_element(f.begin(), f.end()) - f.begin());
  if (b == 0 || b + 1 >= n) return {xs[b], false};
  const double curvature = f[b - 1] - 2.0 * f[b] + f[b + 1];
  if (!(curvature > 0.0)) return {xs[b], false};
  return {xs[b] + 0.5 * h * (f[b - 1] - f[b + 1]) / curvature, true};
}

std::string format_double(const char* fmt, double a, double b = 0.0) {
  char buf[512];
  std::snprintf(buf, sizeof buf, fmt, a, b);
  return buf;
}

}  // namespace

double attitude_rate_rms_dps(const std::vector<GroundRay>& rays, double scan_period_s) {
  constexpr std::int64_t kWindow = 8;
  // The mean attitude of each window of scans (sign-aligned quaternion sum).
  std::vector<std::pair<std::int64_t, Eigen::Vector4d>> windows;
  for (const GroundRay& r : rays) {
    const std::int64_t w = r.scan / kWindow;
    Eigen::Vector4d q = r.q_ned_body.coeffs();
    if (windows.empty() || windows.back().first != w) {
      windows.emplace_back(w, Eigen::Vector4d::Zero());
    } else if (windows.back().second.dot(q) < 0.0) {
      q = -q;
    }
    windows.back().second += q;
  }
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = 1; i < windows.size(); ++i) {
    const std::int64_t dw = windows[i].first - windows[i - 1].first;
    if (dw <= 0 || dw > 4) continue;  // a gap in the flight: no rate across it
    const Eigen::Quaterniond a(Eigen::Vector4d(windows[i - 1].second.normalized()));
    const Eigen::Quaterniond b(Eigen::Vector4d(windows[i].second.normalized()));
    const double rate = a.angularDistance(b) / (static_cast<double>(dw * kWindow) * scan_period_s);
    sum += rate * rate;
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) * kRadToDeg : 0.0;
}

OffsetResult estimate_time_offset(const RaysAtOffset& rays_at, const Mount& configured,
                                  const EstimatorOptions& estimator, const OffsetOptions& o) {
  OffsetResult out;
  const int parts = std::max(2, o.parts);
  const double h = o.step_ms;
  const int n = static_cast<int>(std::floor(o.half_range_ms / h + 1e-9));
  std::vector<std::vector<double>> part_scores(static_cast<std::size_t>(parts));
  std::vector<EstimateResult> fits;
  std::int64_t scan_min = 0, scan_max = 0;
  for (int i = -n; i <= n; ++i) {
    const double x = i * h;
    const std::vector<GroundRay> rays = rays_at(x);
    EstimateResult est = estimate_mount(rays, configured, estimator);
    if (!est.ok) {
      out.message = format_double("the mount fit failed at an offset of %.0f ms: ", x) + est.message;
      return out;
    }
    if (i == -n) {
      scan_min = rays.front().scan;
      scan_max = rays.back().scan;
      out.attitude_rate_dps = attitude_rate_rms_dps(rays);
    }
    // The clipped squared down-residuals about the fitted plane, with the fitted mount.
    const RayTable table(est.mount);
    const double d0 = est[Param::kGroundD].value, sn = est[Param::kSlopeN].value,
                 se = est[Param::kSlopeE].value;
    const double clip2 = o.clip_m * o.clip_m;
    std::vector<double> sum(static_cast<std::size_t>(parts), 0.0);
    std::vector<std::size_t> count(static_cast<std::size_t>(parts), 0);
    double total = 0.0;
    for (const GroundRay& r : rays) {
      const Eigen::Vector3d p =
          r.p_ned + r.q_ned_body * table.point_body(r.step, r.range_m);
      const double plane = d0 + sn * (p.x() - est.n_ref) + se * (p.y() - est.e_ref);
      const double loss = std::min((p.z() - plane) * (p.z() - plane), clip2);
      const std::int64_t k = std::clamp<std::int64_t>(
          (r.scan - scan_min) * parts / std::max<std::int64_t>(1, scan_max - scan_min + 1), 0,
          parts - 1);
      sum[static_cast<std::size_t>(k)] += loss;
      ++count[static_cast<std::size_t>(k)];
      total += loss;
    }
    out.offsets_ms.push_back(x);
    out.scores_m2.push_back(total / static_cast<double>(std::max<std::size_t>(1, rays.size())));
    for (int k = 0; k < parts; ++k) {
      const std::size_t kk = static_cast<std::size_t>(k);
      part_scores[kk].push_back(count[kk] ? sum[kk] / static_cast<double>(count[kk]) : 0.0);
    }
    fits.push_back(std::move(est));
  }
  out.ok = true;
  const Vertex best = vertex(out.offsets_ms, out.scores_m2, h);
  const std::size_t b = static_cast<std::size_t>(
      std::min_element(out.scores_m2.begin(), out.scores_m2.end()) - out.scores_m2.begin());
  out.mount = fits[b];
  out.value_ms = best.x;
  double mean = 0.0, var = 0.0;
  std::vector<double> xs;
  for (const auto& s : part_scores) xs.push_back(vertex(out.offsets_ms, s, h).x);
  for (double x : xs) mean += x / parts;
  for (double x : xs) var += (x - mean) * (x - mean) / (parts - 1);
  out.sigma_ms = std::sqrt(var / parts);
  out.observable = best.interior && out.sigma_ms <= o.max_sigma_ms;
  if (!out.observable) {
    if (out.attitude_rate_dps < o.min_rate_dps) {
      out.why_not = format_double(
          "the attitude hardly changed (rms rate %.1f deg/s over 0.2 s), and a time offset "
          "moves the returns only as much as the attitude changes within it: fly over the flat "
          "ground with sway or turns",
          out.attitude_rate_dps);
    } else if (!best.interior) {
      out.why_not = format_double(
          "the ground's scatter is lowest at the edge of the offsets searched (%.0f ms of "
          "±%.0f): the offset may lie beyond them, or the flight does not single one out",
          best.x, o.half_range_ms);
    } else {
      out.why_not = format_double(
          "the parts of the flight disagree (their minima scatter by ±%.1f ms, with an rms "
          "attitude rate of %.1f deg/s): fly longer, or with more sway",
          out.sigma_ms * std::sqrt(static_cast<double>(parts)), out.attitude_rate_dps);
    }
  }
  return out;
}

}  // namespace slant::calibrate
