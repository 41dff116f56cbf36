#include "slant/height_filter.hpp"

#include <algorithm>
#include <cmath>

namespace slant {

const FilteredHeight& HeightFilter::update(std::int64_t t_ns, double vz_ned_mps, double ground_rate_ned_mps,
                                           bool has_measurement, double z_m, double sigma_m) {
  out_.glitch = false;
  out_.reset = false;
  const double gap_s = static_cast<double>(t_ns - last_measurement_ns_) * 1e-9;
  if (started_ && gap_s > config_.max_gap_s) started_ = false;
  if (!started_) {
    if (!has_measurement) {
      out_.valid = false;
      return out_;
    }
    h_ = z_m;
    p_ = sigma_m * sigma_m;
    t_ns_ = last_measurement_ns_ = t_ns;
    started_ = true;
    glitches_ = 0;
    out_ = FilteredHeight{std::sqrt(p_) <= config_.max_sigma_m, h_, std::sqrt(p_), false, true};
    return out_;
  }
  // Predict: h = ground_d - body_d, so dh/dt = ground rate - vz.
  const double dt = std::max(0.0, static_cast<double>(t_ns - t_ns_) * 1e-9);
  t_ns_ = t_ns;
  h_ += (ground_rate_ned_mps - vz_ned_mps) * dt;
  p_ += (config_.terrain_sigma * config_.terrain_sigma +
         config_.velocity_sigma_mps * config_.velocity_sigma_mps) * dt;
  if (has_measurement) {
    const double r = sigma_m * sigma_m;
    const double innovation = z_m - h_;
    const double s = p_ + r;
    const double gate = std::max(config_.gate_min_m, config_.gate_sigmas * std::sqrt(s));
    if (std::abs(innovation) > gate) {
      out_.glitch = true;
      if (++glitches_ >= config_.glitch_reset_count) {  // the ground really moved: follow it
        h_ = z_m;
        p_ = r;
        glitches_ = 0;
        out_.reset = true;
      }
    } else {
      const double k = p_ / s;
      h_ += k * innovation;
      p_ *= (1.0 - k);
      glitches_ = 0;
    }
    last_measurement_ns_ = t_ns;
  }
  out_.valid = std::sqrt(p_) <= config_.max_sigma_m;
  out_.height_m = h_;
  out_.sigma_m = std::sqrt(p_);
  return out_;
}

}  // namespace slant
