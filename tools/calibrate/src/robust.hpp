#pragma once
// The robust pieces both of slant-calibrate's fits use: the residuals' MAD
// scale, and Huber's influence with hard rejection.
#include <algorithm>
#include <cmath>
#include <vector>

#include "slant/calibrate/mount_estimator.hpp"

namespace slant::calibrate {

// 1.4826 x the median |residual| (a sigma for Gaussian residuals), at least
// `floor`. `scratch` is reused.
inline double robust_scale(const std::vector<double>& res, std::vector<double>& scratch, double floor) {
  scratch.resize(res.size());
  for (std::size_t i = 0; i < res.size(); ++i) scratch[i] = std::abs(res[i]);
  const auto mid = scratch.begin() + static_cast<std::ptrdiff_t>(scratch.size() / 2);
  std::nth_element(scratch.begin(), mid, scratch.end());
  return std::max(floor, 1.4826 * *mid);
}

// Huber's psi with hard rejection beyond reject_k: the weight of a residual
// in the Gauss-Newton step, its psi, and whether it is in the quadratic core.
struct Influence {
  double weight, psi;
  bool core;
};
inline Influence influence(double r, double scale, const EstimatorOptions& o) {
  const double a = std::abs(r);
  const double k = o.huber_k * scale;
  if (a <= k) return {1.0, r, true};
  if (a <= o.reject_k * scale) return {k / a, std::copysign(k, r), false};
  return {0.0, 0.0, false};
}

}  // namespace slant::calibrate
