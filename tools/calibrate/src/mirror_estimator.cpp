#include "slant/calibrate/mirror_estimator.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

#include "robust.hpp"

namespace slant::calibrate {

namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
constexpr double kMinScale_m = 1e-4;  // floor of the robust scale
constexpr double kDerivativeStep = 1e-6;  // [m] and [rad]
// Weak priors that keep a step finite along a direction the data do not see.
constexpr double kPriorRange_m = 0.5, kPriorTilt_rad = 10.0 * kDegToRad;
constexpr double kMaxRangeSigma_m = 0.02;  // beyond: the range is not observable
constexpr int kIterations = 15;
constexpr int kBlockFactor = 4;  // blocks of 4x the mount's scans (1 s at 40 Hz): the more cautious cluster

Mirror mirror_of(const Vec3& x, Mirror m) {
  m.range_m = x[0];
  m.tilt_forward_rad = x[1];
  m.tilt_right_rad = x[2];
  return m;
}

struct Plane {
  double d0, sn, se, n_ref, e_ref;
  double at(const Vec3& p) const { return d0 + sn * (p.x() - n_ref) + se * (p.y() - e_ref); }
};

// Down-residuals of every ray against the plane for the mirror x.
void residuals(const std::vector<GroundRay>& rays, const Mount& mount, const Vec3& x, const Plane& plane,
               std::vector<double>& out) {
  Mount m = mount;
  m.mirror = mirror_of(x, mount.mirror);
  const RayTable table(m);
  out.resize(rays.size());
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const GroundRay& r = rays[i];
    const Vec3 p = r.p_ned + r.q_ned_body * table.point_body(r.step, r.range_m);
    out[i] = p.z() - plane.at(p);
  }
}


}  // namespace

MirrorEstimate estimate_mirror(const std::vector<GroundRay>& rays, const EstimateResult& fit,
                               const EstimatorOptions& o) {
  MirrorEstimate out;
  const Mirror& configured = fit.mount.mirror;
  out.mirror = configured;
  out.rays = rays.size();
  out.range_m.value = configured.range_m;
  out.tilt_forward_rad.value = configured.tilt_forward_rad;
  out.tilt_right_rad.value = configured.tilt_right_rad;
  if (!configured.present()) {
    out.message = "no mirror configured ([mount] mirror_steps)";
    return out;
  }
  if (!fit.ok) {
    out.message = "the mount's fit failed: no ground plane to hold the mirror's returns to";
    return out;
  }
  if (static_cast<int>(rays.size()) < o.min_rays / 4) {
    out.message = "only " + std::to_string(rays.size()) + " returns by way of the mirror";
    return out;
  }
  const Plane plane{fit[Param::kGroundD].value, fit[Param::kSlopeN].value, fit[Param::kSlopeE].value, fit.n_ref,
                    fit.e_ref};
  const Vec3 x0(configured.range_m, configured.tilt_forward_rad, configured.tilt_right_rad);
  const Vec3 prior(kPriorRange_m, kPriorTilt_rad, kPriorTilt_rad);
  Vec3 x = x0;
  std::vector<double> res, plus, minus, scratch;
  std::vector<Vec3> jac(rays.size());
  double scale = 0.0;
  const auto linearise = [&] {
    residuals(rays, fit.mount, x, plane, res);
    for (int k = 0; k < 3; ++k) {
      Vec3 h = Vec3::Zero();
      h[k] = kDerivativeStep;
      residuals(rays, fit.mount, x + h, plane, plus);
      residuals(rays, fit.mount, x - h, plane, minus);
      for (std::size_t i = 0; i < rays.size(); ++i) jac[i][k] = (plus[i] - minus[i]) / (2.0 * kDerivativeStep);
    }
    scale = robust_scale(res, scratch, kMinScale_m);
  };
  // Huber weights, rejection beyond reject_k scales: Gauss-Newton on the weighted normal equations.
  const auto weight = [&](double r) { return influence(r, scale, o).weight; };
  for (int it = 0; it < kIterations; ++it) {
    linearise();
    Mat3 a = Mat3::Zero();
    Vec3 g = Vec3::Zero();
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const double w = weight(res[i]);
      a += w * jac[i] * jac[i].transpose();
      g += w * res[i] * jac[i];
    }
    for (int k = 0; k < 3; ++k) {
      const double info = scale * scale / (prior[k] * prior[k]);
      a(k, k) += info;
      g[k] += info * (x[k] - x0[k]);
    }
    const Vec3 step = -a.ldlt().solve(g);
    x += step;
    if (std::abs(step[0]) < 1e-7 && std::abs(step[1]) < 1e-7 && std::abs(step[2]) < 1e-7) break;
  }
  linearise();
  // Uncertainty: the sandwich A^-1 B A^-1 over blocks of consecutive scans
  // (the attitude's error is common to a scan and its neighbours).
  Mat3 a = Mat3::Zero(), b = Mat3::Zero();
  Vec3 block_sum = Vec3::Zero();
  std::int64_t block = -1;
  int blocks = 0;
  double sum_r2 = 0.0;
  const int per_block = std::max(1, o.scans_per_block * kBlockFactor);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const double w = weight(res[i]);
    const std::int64_t this_block = rays[i].scan / per_block;
    if (this_block != block) {
      b += block_sum * block_sum.transpose();
      block_sum.setZero();
      block = this_block;
      ++blocks;
    }
    if (w == 0.0) continue;
    ++out.rays_used;
    sum_r2 += res[i] * res[i];
    a += w * jac[i] * jac[i].transpose();
    block_sum += w * res[i] * jac[i];
  }
  b += block_sum * block_sum.transpose();
  for (int k = 0; k < 3; ++k) a(k, k) += scale * scale / (prior[k] * prior[k]);
  const Mat3 a_inv = a.inverse();
  const Mat3 cov = (blocks > 1 ? blocks / (blocks - 1.0) : 1.0) * a_inv * b * a_inv;
  out.residual_rms_m = out.rays_used ? std::sqrt(sum_r2 / static_cast<double>(out.rays_used)) : 0.0;
  // The plane's height error moves every return of the mirror with it.
  double dz_drange = 0.0;
  for (const Vec3& j : jac) dz_drange += j[0];
  dz_drange = std::abs(dz_drange / static_cast<double>(jac.size()));
  const double plane_part = dz_drange > 0.1 ? fit[Param::kGroundD].sigma / dz_drange : kPriorRange_m;
  MirrorParam* params[3] = {&out.range_m, &out.tilt_forward_rad, &out.tilt_right_rad};
  const double limits[3] = {kMaxRangeSigma_m, o.max_angle_sigma_rad * 4.0, o.max_angle_sigma_rad * 4.0};
  for (int k = 0; k < 3; ++k) {
    MirrorParam& p = *params[k];
    const double v = std::max({cov(k, k), a_inv(k, k) * scale * scale, 0.0});
    p.sigma = std::sqrt(k == 0 ? v + plane_part * plane_part : v);
    p.estimated = p.sigma <= limits[k];
    p.value = p.estimated ? x[k] : x0[k];
  }
  out.mirror = mirror_of(Vec3(out.range_m.value, out.tilt_forward_rad.value, out.tilt_right_rad.value), configured);
  out.ok = true;
  return out;
}

}  // namespace slant::calibrate
