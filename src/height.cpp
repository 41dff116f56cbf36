#include "slant/height.hpp"

#include <algorithm>
#include <cmath>

namespace slant {

const char* to_string(HeightStatus s) {
  switch (s) {
    case HeightStatus::kValid: return "valid";
    case HeightStatus::kNoNavigation: return "no navigation";
    case HeightStatus::kTooSteep: return "too steep";
    case HeightStatus::kTooHigh: return "too high";
    case HeightStatus::kTooFewGroundRays: return "too few ground rays";
    case HeightStatus::kGroundNotSeen: return "ground below not seen";
  }
  return "?";
}

const char* to_string(HeightSource s) {
  switch (s) {
    case HeightSource::kNone: return "none";
    case HeightSource::kScan: return "scan";
    case HeightSource::kTerrain: return "terrain";
    case HeightSource::kPredicted: return "predicted";
    case HeightSource::kMirror: return "mirror";
  }
  return "?";
}

double median_in_place(double* values, int n) {
  const auto mid = static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(values, values + mid, values + n);
  const double upper = values[mid];
  if (n % 2 == 1) return upper;
  const double lower = *std::max_element(values, values + mid);
  return 0.5 * (lower + upper);
}

const HeightEstimate& HeightEstimator::finish(std::int64_t t_ns, HeightStatus status_override) {
  HeightEstimate e;
  e.rays_used = n_;
  if (status_override != HeightStatus::kValid) {
    e.status = status_override;
  } else if (n_ < config_.min_ground_rays) {
    // Nothing came back from most of the rays that look down: out of range.
    e.status = n_no_return_ > 2 * std::max(n_, config_.min_ground_rays / 2)
                   ? HeightStatus::kTooHigh
                   : HeightStatus::kTooFewGroundRays;
  } else {
    e.status = HeightStatus::kValid;
  }
  if (!e.valid()) {
    last_ = e;
    return last_;
  }
  e.scan_median_m = median_in_place(heights_.data(), n_);

  const int window = std::clamp(config_.window, 1, kMaxWindow);
  if (last_valid_t_ns_ != INT64_MIN &&
      static_cast<double>(t_ns - last_valid_t_ns_) * 1e-9 > config_.max_gap_s) {
    n_history_ = 0;
    history_head_ = 0;
  }
  history_[static_cast<std::size_t>(history_head_)] = e.scan_median_m;
  history_head_ = (history_head_ + 1) % window;
  n_history_ = std::min(n_history_ + 1, window);
  std::array<double, kMaxWindow> tmp{};
  std::copy_n(history_.begin(), n_history_, tmp.begin());
  e.height_m = median_in_place(tmp.data(), n_history_);
  e.source = HeightSource::kScan;
  last_valid_t_ns_ = t_ns;
  last_ = e;
  return last_;
}

}  // namespace slant
