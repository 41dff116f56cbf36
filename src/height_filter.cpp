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
    out_.sigma_m = std::sqrt(p_ + common_ * common_ + 0.25 * disagreement * disagreement);
    out_.valid = out_.sigma_m <= config_.max_sigma_m;
  };
  const double r = sigma_m * sigma_m;
  if (!started_) {
    if (!has_measurement) {
      out_.valid = false;
      return out_;
    }
    h_ = z_m;
    p_ = r;
    common_ = common_sigma_m;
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
    // The estimate's common error and the measurement's share, at most, the
    // smaller of the two: a smaller one is the larger with part of it
    // resolved (a slope fitted from more lines), a larger one the smaller
    // with something new added; and only as far as they are correlated.
    const double c = common_, cm = common_sigma_m;
    const double shared = std::clamp(common_correlation, 0.0, 1.0) * std::min(c, cm) * std::min(c, cm);
    const double innovation = z_m - h_;
    const double s = p_ + c * c + r + cm * cm - 2.0 * shared;
    const double gate = std::max(config_.gate_min_m, config_.gate_sigmas * std::sqrt(std::max(s, 0.0)));
    if (std::abs(innovation) > gate) {
      out_.glitch = true;
      disagreement = innovation;
      if (++glitches_ >= config_.glitch_reset_count) {  // the ground really moved: follow it
        h_ = z_m;
        p_ = r;
        common_ = cm;
        glitches_ = 0;
        out_.reset = true;
      }
    } else if (s > 0.0) {
      // The gain weighs the whole errors, the white parts and what of the
      // common parts is not shared (shared parts cancel in the innovation).
      const double k = std::clamp((p_ + c * c - shared) / s, 0.0, 1.0);
      h_ += k * innovation;
      p_ = (1.0 - k) * (1.0 - k) * p_ + k * k * r;
      common_ = std::sqrt(std::max(0.0, (1.0 - k) * (1.0 - k) * c * c + k * k * cm * cm +
                                            2.0 * k * (1.0 - k) * shared));
      glitches_ = 0;
    }
    last_measurement_ns_ = t_ns;
  }
  finish();
  return out_;
}

}  // namespace slant
