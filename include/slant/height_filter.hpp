#pragma once
// Beyond the paper: height over time with the navigation's vertical velocity,
// a one-state Kalman filter in the spirit of PX4's terrain estimator and
// ArduPilot's surface tracking. Climbs and descents are predicted from the
// vertical velocity, so they are followed without lag, while white
// measurement noise (attitude noise, mostly) averages out. A measurement far
// outside the prediction is a glitch and is ignored — unless it persists,
// which means the ground really changed (a step): then the filter resets.
#include <cmath>
#include <cstdint>

namespace slant {

struct HeightFilterConfig {
  double terrain_sigma = 0.05;      // unexpected change of the ground below, random walk [m/sqrt(s)]
  double velocity_sigma_mps = 0.1;  // error of the navigation's vertical velocity
  double gate_sigmas = 4.0;         // innovation gate
  double gate_min_m = 0.25;         // never gate tighter than this
  int glitch_reset_count = 8;       // this many gated measurements in a row: reset
  double max_gap_s = 2.0;           // no measurement for this long: start again (until then: predicted)
  double max_sigma_m = 2.0;         // a height less certain than this is withheld
};

struct FilteredHeight {
  bool valid = false;
  double height_m = 0.0;
  double sigma_m = 0.0;  // white and common parts together
  bool glitch = false;  // the last measurement was gated out
  bool reset = false;   // the filter (re)started on the last measurement
};

// The white error of a stream of measurements of the ground's down coordinate,
// learnt from the stream itself: half the mean square of differences `kLag`
// scans apart (far enough apart that the navigation's attitude errors, smoothed
// by interpolation, no longer correlate), over about the last two seconds.
// Robust: a difference beyond 4 sigma counts as 4 sigma, so steps and glitches
// do not inflate it.
class NoiseEstimate {
 public:
  static constexpr int kLag = 4;
  explicit NoiseEstimate(double prior_sigma_m, int memory_scans = 80)
      : prior_var_(prior_sigma_m * prior_sigma_m), memory_(memory_scans) { reset(); }
  void add(double ground_d_m);
  // Variance of one measurement; the prior until kLag + 1 measurements came in.
  // The memory is sample-weighted at first, then exponential.
  double variance() const { return samples_ > 0 ? var_ : prior_var_; }
  // Enough differences averaged for the variance to gate by (its relative
  // error about sqrt(2 / kLearnt)); before that it is mostly the prior.
  static constexpr int kLearnt = 8;
  bool learnt() const { return samples_ >= kLearnt; }
  void reset() { head_ = filled_ = samples_ = 0; var_ = prior_var_; }

 private:
  double prior_var_;
  int memory_;
  double ring_[kLag]{};
  int head_ = 0, filled_ = 0;  // the ring of the last kLag measurements
  int samples_ = 0;            // differences averaged (counts up to memory_ only)
  double var_ = 0.0;
};

class HeightFilter {
 public:
  explicit HeightFilter(const HeightFilterConfig& config = {}) : config_(config) {}

  // Moves the estimate to t_ns with the vertical velocity (NED, down positive)
  // and the rate at which the ground below goes down as the aircraft moves
  // over it (slope times ground speed, NED), then, if has_measurement, fuses
  // z_m. Its error has a white part (sigma_m, independent from scan to scan)
  // and a common part (common_sigma_m, e.g. the slope between the ground seen
  // and the ground below, or the cells a terrain query shares with the last
  // one), correlated with the last measurement's common part by
  // common_correlation (1: the same error, 0: an independent one, as when the
  // source changes). Averaging shrinks only the white part; a measurement
  // whose common error is not shared with the estimate's is weighed by its
  // whole error. FilteredHeight::sigma_m holds both parts.
  const FilteredHeight& update(std::int64_t t_ns, double vz_ned_mps, double ground_rate_ned_mps,
                               bool has_measurement, double z_m, double sigma_m, double common_sigma_m = 0.0,
                               double common_correlation = 1.0);
  // The ground below may have changed by sigma_m without a measurement
  // saying so (the aircraft left the ground it has seen): a common error
  // the estimate carries from now on.
  void widen(double sigma_m) { other_var_ += sigma_m * sigma_m; }
  // Whether a measurement far outside the prediction is gated out (the
  // default). Off while the measurements' white error is still being learnt:
  // a gate needs to know the noise it gates, and with a prior too small for
  // the aircraft's noise the first scan's error would shut out the next.
  void gate_measurements(bool on) { gating_ = on; }
  const FilteredHeight& last() const { return out_; }
  void reset() { started_ = false; out_ = {}; }

 private:
  HeightFilterConfig config_;
  bool started_ = false;
  // The estimate and its error: a white part (variance p_), alpha_ times the
  // common error of the source measuring now (sigma common_), and the common
  // errors of earlier sources or ground left behind (variance other_var_).
  double h_ = 0.0, p_ = 0.0;
  double alpha_ = 0.0, common_ = 0.0, other_var_ = 0.0;
  std::int64_t t_ns_ = 0;
  std::int64_t last_measurement_ns_ = 0;
  int glitches_ = 0;
  bool gating_ = true;
  FilteredHeight out_;
};

}  // namespace slant
