#include "slant/height_filter.hpp"

#include <algorithm>
#include <cmath>

namespace slant {

void NoiseEstimate::add(double ground_d_m) {
  double& slot = ring_[head_];
  if (filled_ == kLag) {
    const double limit = 4.0 * std::sqrt(2.0 * var_);
    const double d = std::clamp(ground_d_m - slot, -limit, limit);
    samples_ = std::min(samples_ + 1, memory_);
    const double w = 1.0 / std::min(samples_ + 1, memory_);  // the prior counts as one sample
    var_ += w * (0.5 * d * d - var_);
  }
  slot = ground_d_m;
  head_ = (head_ + 1) % kLag;
  filled_ = std::min(filled_ + 1, kLag);
}

const FilteredHeight& HeightFilter::update(std::int64_t t_ns, double vz_ned_mps, double ground_rate_ned_mps,
                                           bool has_measurement, double z_m, double sigma_m,
                                           double common_sigma_m, double common_correlation) {
  out_.glitch = false;
  out_.reset = false;
  const double gap_s = static_cast<double>(t_ns - last_measurement_ns_) * 1e-9;
  if (started_ && gap_s > config_.max_gap_s) started_ = false;
  double disagreement = 0.0;  // of a gated-out measurement: the estimate is in doubt by half of it
  const auto finish = [&] {
    out_.height_m = h_;
    out_.sigma_m = std::sqrt(p_ + alpha_ * alpha_ * common_ * common_ + other_var_ +
                             0.25 * disagreement * disagreement);
    out_.valid = out_.sigma_m <= config_.max_sigma_m;
  };
  const double r = sigma_m * sigma_m;
  const auto start = [&] {
    h_ = z_m;
    p_ = r;
    alpha_ = 1.0;
    other_var_ = 0.0;
    common_ = common_sigma_m;
  };
  if (!started_) {
    if (!has_measurement) {
      out_.valid = false;
      return out_;
    }
    start();
    t_ns_ = last_measurement_ns_ = t_ns;
    started_ = true;
    glitches_ = 0;
    out_.reset = true;
    finish();
    return out_;
  }
  // Predict: h = ground_d - body_d, so dh/dt = ground rate - vz.
  const double dt = std::max(0.0, static_cast<double>(t_ns - t_ns_) * 1e-9);
  t_ns_ = t_ns;
  h_ += (ground_rate_ned_mps - vz_ned_mps) * dt;
  p_ += (config_.terrain_sigma * config_.terrain_sigma +
         config_.velocity_sigma_mps * config_.velocity_sigma_mps) * dt;
  if (has_measurement) {
    // The source's common error moves on, b' = keep b + new: a smaller one
    // is the last with part of it resolved (their covariance is the smaller
    // variance), a larger one the last with something new added, shared
    // only as far as correlated. The estimate's share alpha b is re-expressed
    // in b'; the rest of b goes to the other common errors it carries.
    const double c2 = common_ * common_, cm2 = common_sigma_m * common_sigma_m;
    const double keep = c2 > 0.0 ? std::clamp(common_correlation, 0.0, 1.0) * std::min(c2, cm2) / c2 : 0.0;
    double alpha = 0.0, other_var = other_var_ + alpha_ * alpha_ * c2;
    if (keep > 0.0 && cm2 > 0.0) {
      alpha = alpha_ * keep * c2 / cm2;
      other_var = other_var_ + alpha_ * alpha_ * std::max(0.0, c2 - keep * keep * c2 * c2 / cm2);
    }
    // z = h + b' + white; the estimate's error is its white part, alpha b'
    // and the other common errors.
    const double innovation = z_m - h_;
    const double s = p_ + other_var + r + (alpha - 1.0) * (alpha - 1.0) * cm2;
    const double gate = std::max(config_.gate_min_m, config_.gate_sigmas * std::sqrt(std::max(s, 0.0)));
    if (gating_ && std::abs(innovation) > gate) {
      out_.glitch = true;
      disagreement = innovation;
      if (++glitches_ >= config_.glitch_reset_count) {  // the ground really moved: follow it
        start();
        glitches_ = 0;
        out_.reset = true;
      }
    } else if (s > 0.0) {
      const double k = std::clamp((p_ + other_var + alpha * (alpha - 1.0) * cm2) / s, 0.0, 1.0);
      h_ += k * innovation;
      p_ = (1.0 - k) * (1.0 - k) * p_ + k * k * r;
      alpha_ = (1.0 - k) * alpha + k;
      other_var_ = (1.0 - k) * (1.0 - k) * other_var;
      common_ = common_sigma_m;
      glitches_ = 0;
    }
    last_measurement_ns_ = t_ns;
  }
  finish();
  return out_;
}

}  // namespace slant
