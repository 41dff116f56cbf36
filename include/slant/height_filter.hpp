#pragma once
// Beyond the paper: height over time with the navigation's vertical velocity,
// a one-state Kalman filter in the spirit of PX4's terrain estimator and
// ArduPilot's surface tracking. Climbs and descents are predicted from the
// vertical velocity, so they are followed without lag, while white
// measurement noise (attitude noise, mostly) averages out. A measurement far
// outside the prediction is a glitch and is ignored — unless it persists,
// which means the ground really changed (a step): then the filter resets.
#include <cstdint>

namespace slant {

struct HeightFilterConfig {
  double terrain_sigma = 0.05;      // unexpected change of the ground below, random walk [m/sqrt(s)]
  double velocity_sigma_mps = 0.1;  // error of the navigation's vertical velocity
  double gate_sigmas = 4.0;         // innovation gate
  double gate_min_m = 0.25;         // never gate tighter than this
  int glitch_reset_count = 8;       // this many gated measurements in a row: reset
  double max_gap_s = 0.5;           // no measurement for this long: start again
  double max_sigma_m = 0.10;        // the height is given once its uncertainty is below this
};

struct FilteredHeight {
  bool valid = false;
  double height_m = 0.0;
  double sigma_m = 0.0;
  bool glitch = false;  // the last measurement was gated out
  bool reset = false;   // the filter (re)started on the last measurement
};

class HeightFilter {
 public:
  explicit HeightFilter(const HeightFilterConfig& config = {}) : config_(config) {}

  // Moves the estimate to t_ns with the vertical velocity (NED, down positive)
  // and the rate at which the ground below goes down as the aircraft moves
  // over it (slope times ground speed, NED), then, if has_measurement, fuses
  // z_m with its standard uncertainty sigma_m.
  const FilteredHeight& update(std::int64_t t_ns, double vz_ned_mps, double ground_rate_ned_mps,
                               bool has_measurement, double z_m, double sigma_m);
  const FilteredHeight& last() const { return out_; }
  void reset() { started_ = false; out_ = {}; }

 private:
  HeightFilterConfig config_;
  bool started_ = false;
  double h_ = 0.0, p_ = 0.0;
  std::int64_t t_ns_ = 0;
  std::int64_t last_measurement_ns_ = 0;
  int glitches_ = 0;
  FilteredHeight out_;
};

}  // namespace slant
