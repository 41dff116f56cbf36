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
  config_.moving_history_scans = std::clamp(config_.moving_history_scans, 0, kMaxHistory);
  config_.confirm_drift_steps = std::clamp(config_.confirm_drift_steps, 0, 16);
  config_.confirm_closing_rel = std::clamp(config_.confirm_closing_rel, 0.0, 1.0);
  tan_veil_ = std::tan(std::clamp(config_.veil_max_angle_deg, 0.0, 89.0) * kPi / 180.0);
}

void ScanFilter::reset() {
  history_filled_ = 0;
  history_next_ = 0;
}

bool ScanFilter::confirmed(int step, std::uint32_t mm) const {
  const auto tol_mm = static_cast<std::uint32_t>(config_.confirm_range_m * 1000.0 + config_.confirm_range_rel * mm);
  const std::uint32_t lo_mm = mm > tol_mm ? std::max(mm - tol_mm, kMinValidMm) : kMinValidMm;
  const std::uint32_t hi_mm = mm + tol_mm;
  const int lo = std::max(0, step - config_.confirm_window_steps);
  const int hi = std::min(kMaxSteps - 1, step + config_.confirm_window_steps);
  const auto slot_of = [&](int age) { return static_cast<std::size_t>((history_next_ - age + kMaxHistory) % kMaxHistory); };
  for (int age = 1; age <= std::min(history_filled_, config_.history_scans); ++age) {
    const std::uint32_t* past = history_[slot_of(age)].data();
    for (int s = lo; s <= hi; ++s)
      if (past[s] >= lo_mm && past[s] <= hi_mm) return true;
  }
  if (mm < config_.moving_min_range_m * 1000.0) return false;
  const auto closing_mm = static_cast<std::uint32_t>(config_.confirm_closing_rel * mm);
  for (int age = 1; age <= std::min(history_filled_, config_.moving_history_scans); ++age) {
    const std::uint32_t* past = history_[slot_of(age)].data();
    const bool* stood_out = stood_out_[slot_of(age)].data();
    const int window = config_.confirm_window_steps + age * config_.confirm_drift_steps;
    const int wlo = std::max(0, step - window), whi = std::min(kMaxSteps - 1, step + window);
    const std::uint32_t far_mm = hi_mm + static_cast<std::uint32_t>(age) * closing_mm;
    for (int s = wlo; s <= whi; ++s)
      if (stood_out[s] && past[s] >= lo_mm && past[s] <= far_mm) return true;
  }
  return false;
}

const Scan& ScanFilter::apply(const Scan& in) {
  stats_ = Stats{};
  const int n = std::clamp(in.count, 0, kMaxSteps);
  std::fill(removal_.begin(), removal_.begin() + n, Removal::kKept);
  if (!config_.enabled) return in;
  std::fill(stands_out_.begin(), stands_out_.begin() + n, false);

  out_.copy_header_from(in);
  std::copy(in.range_mm.begin(), in.range_mm.begin() + n, out_.range_mm.begin());
  if (in.has_intensity) std::copy(in.intensity.begin(), in.intensity.begin() + n, out_.intensity.begin());

  // Neighbouring values are `cluster` steps apart; a neighbour is the nearest
  // value with a return within three values (two lost returns do not hide a veil).
  // The line from return i (range ri) to a neighbour's (rj, k values away) runs
  // along ray i when rj sin(k delta) < tan(veil) |rj cos(k delta) - ri|; with
  // cos(k delta) taken as 1 (0.3 mm at 30 m): |rj - ri| > rj sin(k delta) / tan(veil).
  const double delta = std::max(1, in.cluster) * 2.0 * kPi / kStepsPerTurn;
  const float along[4] = {0.0f, static_cast<float>(std::sin(delta) / tan_veil_),
                          static_cast<float>(std::sin(2.0 * delta) / tan_veil_),
                          static_cast<float>(std::sin(3.0 * delta) / tan_veil_)};
  const float min_jump_mm = static_cast<float>(config_.spurious_min_jump_m * 1000.0);
  const float jump_rel = static_cast<float>(config_.spurious_min_jump_rel);
  // The ranges with three values of "no return" either side: no bounds checks below.
  padded_[0] = padded_[1] = padded_[2] = 0u;
  std::copy(in.range_mm.begin(), in.range_mm.begin() + n, padded_.begin() + 3);
  padded_[static_cast<std::size_t>(n) + 3] = padded_[static_cast<std::size_t>(n) + 4] =
      padded_[static_cast<std::size_t>(n) + 5] = 0u;
  const std::uint32_t* r = padded_.data() + 3;

  for (int i = 0; i < n; ++i) {
    const std::uint32_t mm = r[i];
    if (!valid(mm)) continue;
    // Values outside the scan count as no return.
    const std::uint32_t left = r[i - 1], right = r[i + 1];
    const float ri = static_cast<float>(mm);
    // A far neighbour: none, or farther by the jump.
    const float far_mm = ri + std::max(min_jump_mm, jump_rel * ri);
    const bool left_far = !valid(left) || static_cast<float>(left) > far_mm;
    const bool right_far = !valid(right) || static_cast<float>(right) > far_mm;
    // Standing out: nearer than a neighbour's return by the jump, or with
    // neither neighbour near (ground beside one lost return does not).
    stands_out_[static_cast<std::size_t>(i)] =
        (left_far && right_far) || (valid(left) && left_far) || (valid(right) && right_far);
    if (left_far && right_far) {
      if (confirmed(in.step_of(i), mm)) {
        ++stats_.confirmed;
      } else {
        removal_[static_cast<std::size_t>(i)] = Removal::kSpurious;
        out_.range_mm[static_cast<std::size_t>(i)] = kRemovedCode;
        ++stats_.spurious;
      }
      continue;
    }
    int kl = 1, kr = 1;
    std::uint32_t l = left, rr = right;
    if (!valid(l)) l = r[i - 2], kl = 2;
    if (!valid(l)) l = r[i - 3], kl = 3;
    if (!valid(rr)) rr = r[i + 2], kr = 2;
    if (!valid(rr)) rr = r[i + 3], kr = 3;
    if (!valid(l) != !valid(rr)) {
      // Nothing on one side for three values, and a jump to the other: what
      // lies between an edge and the sky (a mixed pixel, or a thin object
      // beside the edge, which the scans before confirm).
      const float other = static_cast<float>(valid(l) ? l : rr);
      const float jump_mm = std::max(min_jump_mm, jump_rel * std::min(other, ri));
      if (std::abs(other - ri) > jump_mm && !confirmed(in.step_of(i), mm)) {
        removal_[static_cast<std::size_t>(i)] = Removal::kVeil;
        out_.range_mm[static_cast<std::size_t>(i)] = kRemovedCode;
        ++stats_.veils;
      }
      continue;
    }
    if (!valid(l) || !valid(rr)) continue;
    if ((l < mm) == (rr < mm) || l == mm || rr == mm) continue;  // not between
    const float fl = static_cast<float>(l), fr = static_cast<float>(rr);
    if (std::abs(fl - ri) > fl * along[kl] && std::abs(fr - ri) > fr * along[kr]) {
      removal_[static_cast<std::size_t>(i)] = Removal::kVeil;
      out_.range_mm[static_cast<std::size_t>(i)] = kRemovedCode;
      ++stats_.veils;
    }
  }
  if (out_.has_intensity && stats_.veils + stats_.spurious > 0)
    for (int i = 0; i < n; ++i)
      if (removal_[static_cast<std::size_t>(i)] != Removal::kKept) out_.intensity[static_cast<std::size_t>(i)] = 0;

  // Remember the raw ranges by step for the scans after.
  if (std::max(config_.history_scans, config_.moving_history_scans) > 0) {
    auto& slot = history_[static_cast<std::size_t>(history_next_)];
    auto& stood_out = stood_out_[static_cast<std::size_t>(history_next_)];
    const int first = in.first_step;
    if (in.cluster <= 1 && first >= 0 && first + n <= kMaxSteps) {
      std::fill(slot.begin(), slot.begin() + first, 0u);
      std::copy(in.range_mm.begin(), in.range_mm.begin() + n, slot.begin() + first);
      std::fill(slot.begin() + first + n, slot.end(), 0u);
      std::fill(stood_out.begin(), stood_out.begin() + first, false);
      std::copy(stands_out_.begin(), stands_out_.begin() + n, stood_out.begin() + first);
      std::fill(stood_out.begin() + first + n, stood_out.end(), false);
      if (stats_.veils > 0)  // a mixed pixel confirms nothing
        for (int i = 0; i < n; ++i)
          if (removal_[static_cast<std::size_t>(i)] == Removal::kVeil) slot[static_cast<std::size_t>(first + i)] = 0u;
    } else {
      std::fill(slot.begin(), slot.end(), 0u);
      std::fill(stood_out.begin(), stood_out.end(), false);
      for (int i = 0; i < n; ++i) {
        const int step = in.step_of(i);
        if (step < 0 || step >= kMaxSteps) continue;
        slot[static_cast<std::size_t>(step)] = in.range_mm[static_cast<std::size_t>(i)];
        stood_out[static_cast<std::size_t>(step)] = stands_out_[static_cast<std::size_t>(i)];
      }
    }
    history_next_ = (history_next_ + 1) % kMaxHistory;
    history_filled_ = std::min(history_filled_ + 1, kMaxHistory);
  }
  return out_;
}

}  // namespace slant
