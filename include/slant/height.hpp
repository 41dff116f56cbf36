#pragma once
// Step 1 of the method: height above ground from the per-ray heights of one
// scan (h_i = |l_g| cos tau, the vertical drop from the body origin to each
// ground return), combined by a median over the scan and the previous scans.
// Validity is explicit: the output says why there is no height.
#include <array>
#include <cstdint>

#include "slant/scan.hpp"

namespace slant {

enum class HeightStatus {
  kValid,
  kNoNavigation,      // no attitude/position for the scan's time (or older than allowed)
  kTooSteep,          // tilt beyond max_tilt: the rays do not look at the ground below
  kTooHigh,           // the downward rays return nothing: ground beyond the range
  kTooFewGroundRays,  // too few returns that can be ground (dropouts, obstacles, fog)
  kGroundNotSeen,     // terrain method: the ground below not seen well enough yet (e.g. hovering where it never flew)
};
const char* to_string(HeightStatus s);

struct HeightConfig {
  int window = 5;                   // scans whose medians are combined (current + previous)
  int min_ground_rays = 30;         // returns needed in one scan
  double max_tilt_deg = 30.0;       // beyond this roll/pitch no height is given
  double max_ray_angle_deg = 88.0;  // rays flatter than this to the vertical are not used
  double max_gap_s = 0.5;           // after a gap this long the history starts anew
};

// Where a height came from.
enum class HeightSource : std::uint8_t {
  kNone,
  kScan,       // this scan's rays (the paper's median over the recent scans)
  kTerrain,    // the ground model below the aircraft
  kPredicted,  // no measurement this scan: the filter's prediction (short gaps only)
  kMirror,     // the rays the mount's mirror turns to the ground right below
};
const char* to_string(HeightSource s);

struct HeightEstimate {
  HeightStatus status = HeightStatus::kTooFewGroundRays;
  HeightSource source = HeightSource::kNone;
  double height_m = 0.0;     // body origin above ground; meaningful when valid()
  double sigma_m = 0.0;      // standard uncertainty of height_m (0: not estimated)
  double scan_median_m = 0.0;
  int rays_used = 0;
  bool valid() const { return status == HeightStatus::kValid; }
};

class HeightEstimator {
 public:
  explicit HeightEstimator(const HeightConfig& config = {}) : config_(config) {}

  // Per scan: begin(), then add_ray() for every ray that points down and
  // returned, then finish(). count_no_return() for downward rays with no echo.
  void begin() { n_ = 0; n_no_return_ = 0; }
  void add_ray(double height_m) {
    if (n_ < kMaxSteps) heights_[static_cast<std::size_t>(n_++)] = height_m;
  }
  void count_no_return() { ++n_no_return_; }
  // Closes the scan; status_override (not kValid) marks a scan without nav or too steep.
  const HeightEstimate& finish(std::int64_t t_ns, HeightStatus status_override = HeightStatus::kValid);

  const HeightEstimate& last() const { return last_; }
  void reset() {
    n_history_ = 0;
    history_head_ = 0;
  }

 private:
  static constexpr int kMaxWindow = 64;
  HeightConfig config_;
  std::array<double, kMaxSteps> heights_{};
  int n_ = 0;
  int n_no_return_ = 0;
  std::array<double, kMaxWindow> history_{};
  int n_history_ = 0;
  int history_head_ = 0;
  std::int64_t last_valid_t_ns_ = INT64_MIN;
  HeightEstimate last_;
};

// Median of values[0..n) (reorders them). n > 0.
double median_in_place(double* values, int n);

}  // namespace slant
