#include "slant/scan_filter.hpp"

#include <algorithm>
#include <cmath>

namespace slant {

namespace {

constexpr double kPi = 3.14159265358979323846;
// Values below DMIN are codes (scip2.md).
constexpr std::uint32_t kMinValidMm = 23;

bool valid(std::uint32_t mm) { return mm >= kMinValidMm; }

}  // namespace

ScanFilter::ScanFilter(const ScanFilterConfig& config) : config_(config) {
  config_.history_scans = std::clamp(config_.history_scans, 0, kMaxHistory);
  config_.confirm_window_steps = std::clamp(config_.confirm_window_steps, 0, 64);
  tan_veil_ = std::tan(std::clamp(config_.veil_max_angle_deg, 0.0, 89.0) * kPi / 180.0);
}

void ScanFilter::reset() {
  history_filled_ = 0;
  history_next_ = 0;
}

bool ScanFilter::confirmed(int step, double range_m) const {
  const double tol_m = config_.confirm_range_m + config_.confirm_range_rel * range_m;
  const int lo = std::max(0, step - config_.confirm_window_steps);
  const int hi = std::min(kMaxSteps - 1, step + config_.confirm_window_steps);
  for (int h = 0; h < history_filled_; ++h) {
    const auto& past = history_[static_cast<std::size_t>(h)];
    for (int s = lo; s <= hi; ++s) {
      const std::uint32_t mm = past[static_cast<std::size_t>(s)];
      if (valid(mm) && std::abs(mm * 1e-3 - range_m) <= tol_m) return true;
    }
  }
  return false;
}

const Scan& ScanFilter::apply(const Scan& in) {
  stats_ = Stats{};
  const int n = std::clamp(in.count, 0, kMaxSteps);
  std::fill(removal_.begin(), removal_.begin() + n, Removal::kKept);
  if (!config_.enabled) return in;

  out_.first_step = in.first_step;
  out_.last_step = in.last_step;
  out_.cluster = in.cluster;
  out_.count = in.count;
  out_.sensor_time_ms = in.sensor_time_ms;
  out_.t_step0_ns = in.t_step0_ns;
  out_.step_period_ns = in.step_period_ns;
  out_.has_intensity = in.has_intensity;
  std::copy(in.range_mm.begin(), in.range_mm.begin() + n, out_.range_mm.begin());
  if (in.has_intensity) std::copy(in.intensity.begin(), in.intensity.begin() + n, out_.intensity.begin());

  // Neighbouring values are `cluster` steps apart; a neighbour is the nearest
  // value with a return within two values (one lost return does not hide a veil).
  const double delta = std::max(1, in.cluster) * 2.0 * kPi / kStepsPerTurn;
  const double sin_d[3] = {0.0, std::sin(delta), std::sin(2.0 * delta)};
  const double cos_d[3] = {1.0, std::cos(delta), std::cos(2.0 * delta)};
  // The line from return i (range ri) to a neighbour's (rj, k values away) runs
  // along ray i when rj sin(k delta) < tan(veil) |rj cos(k delta) - ri|.
  auto along_ray = [&](double ri, double rj, int k) {
    return rj * sin_d[k] < tan_veil_ * std::abs(rj * cos_d[k] - ri);
  };
  auto far_beyond = [&](std::uint32_t neighbour_mm, double ri) {
    if (!valid(neighbour_mm)) return true;
    const double jump = std::max(config_.spurious_min_jump_m, config_.spurious_min_jump_rel * ri);
    return neighbour_mm * 1e-3 > ri + jump;
  };
  auto value = [&](int j) -> std::uint32_t {
    return j >= 0 && j < n ? in.range_mm[static_cast<std::size_t>(j)] : 0u;
  };

  for (int i = 0; i < n; ++i) {
    const std::uint32_t mm = in.range_mm[static_cast<std::size_t>(i)];
    if (!valid(mm)) continue;
    const double ri = mm * 1e-3;
    // Values outside the scan count as no return.
    const std::uint32_t left = value(i - 1), right = value(i + 1);
    const int kl = valid(left) ? 1 : valid(value(i - 2)) ? 2 : 0;
    const int kr = valid(right) ? 1 : valid(value(i + 2)) ? 2 : 0;
    if (kl > 0 && kr > 0) {
      const double rl = value(i - kl) * 1e-3, rr = value(i + kr) * 1e-3;
      const bool between = (rl - ri) * (rr - ri) < 0.0;
      if (between && along_ray(ri, rl, kl) && along_ray(ri, rr, kr)) {
        removal_[static_cast<std::size_t>(i)] = Removal::kVeil;
        ++stats_.veils;
        continue;
      }
    }
    if (far_beyond(left, ri) && far_beyond(right, ri)) {
      if (confirmed(in.step_of(i), ri)) {
        ++stats_.confirmed;
      } else {
        removal_[static_cast<std::size_t>(i)] = Removal::kSpurious;
        ++stats_.spurious;
      }
    }
  }
  for (int i = 0; i < n; ++i)
    if (removal_[static_cast<std::size_t>(i)] != Removal::kKept) {
      out_.range_mm[static_cast<std::size_t>(i)] = kRemovedCode;
      if (out_.has_intensity) out_.intensity[static_cast<std::size_t>(i)] = 0;
    }

  // Remember the raw ranges by step for the scans after.
  if (config_.history_scans > 0) {
    auto& slot = history_[static_cast<std::size_t>(history_next_)];
    std::fill(slot.begin(), slot.end(), 0u);
    for (int i = 0; i < n; ++i) {
      const int step = in.step_of(i);
      if (step >= 0 && step < kMaxSteps) slot[static_cast<std::size_t>(step)] = in.range_mm[static_cast<std::size_t>(i)];
    }
    history_next_ = (history_next_ + 1) % config_.history_scans;
    history_filled_ = std::min(history_filled_ + 1, config_.history_scans);
  }
  return out_;
}

}  // namespace slant
