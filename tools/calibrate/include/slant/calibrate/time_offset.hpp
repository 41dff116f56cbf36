#pragma once
// The navigation's time offset (its attitude older than its stamp by X, as
// [pipeline] nav_time_offset_ms) from a flight over flat ground.
//
// For each candidate offset on a grid the flight's rays are carried into NED
// with the attitude looked up X after their own time, the mount and the
// ground plane are fitted (estimate_mount), and the score is the mean of the
// squared down-residuals about that plane, each clipped at `clip_m` (obstacle
// hits add a constant). A wrong offset tilts every ray by the attitude's
// change over the error, so where the attitude changes (sway, turns) the
// score has its minimum at the true offset. The minimum is the vertex of the
// parabola through the best grid point and its neighbours. Its uncertainty is
// the scatter of the same minimum found in `parts` consecutive parts of the
// flight (divided by sqrt(parts)): the attitude error common to a scan makes
// the score's own curvature far too confident.
#include <functional>
#include <string>
#include <vector>

#include "slant/calibrate/mount_estimator.hpp"

namespace slant::calibrate {

struct OffsetOptions {
  double half_range_ms = 60.0;  // candidates from -half_range to +half_range
  double step_ms = 10.0;
  int parts = 6;
  double clip_m = 0.2;
  double max_sigma_ms = 5.0;  // beyond: not observable in this flight
  // Below this rms attitude rate the flight is said to lack attitude changes.
  double min_rate_dps = 3.0;
};

struct OffsetResult {
  bool ok = false;           // a score at every candidate (false: see message)
  std::string message;
  bool observable = false;
  double value_ms = 0.0;     // the estimate (observable) or the best candidate
  double sigma_ms = 0.0;     // 1-sigma from the parts
  std::string why_not;       // when !observable
  double attitude_rate_dps = 0.0;  // rms over 0.2 s, of the flight
  std::vector<double> offsets_ms, scores_m2;  // the curve, for the report
  EstimateResult mount;      // the fit at the best candidate
};

// rays_at(X) gives the flight's ground candidates with the attitude taken X
// milliseconds after each ray's time.
using RaysAtOffset = std::function<std::vector<GroundRay>(double offset_ms)>;

OffsetResult estimate_time_offset(const RaysAtOffset& rays_at, const Mount& configured,
                                  const EstimatorOptions& estimator,
                                  const OffsetOptions& options = {});

// The rms rate of the attitude [deg/s] over windows of 8 scans (0.2 s at 40
// Hz, which averages the navigation's white attitude noise down).
double attitude_rate_rms_dps(const std::vector<GroundRay>& rays, double scan_period_s = 0.025);

}  // namespace slant::calibrate
