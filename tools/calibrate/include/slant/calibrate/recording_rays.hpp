#pragma once
// Ground candidates from a recording: the scanner stream (channel 1) through
// the onboard SCIP parser, the navigation datagrams (channel 3) through the
// onboard MAVLink decoder into a NavBuffer, scans placed in time as the
// onboard chain places them, and a pose for every chosen ray at its own time.
// A scan waits until the navigation has passed its last ray (an offline tool
// can interpolate where the onboard chain must extrapolate).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "slant/calibrate/mount_estimator.hpp"
#include "slant/config_file.hpp"
#include "slant/slog/reader.hpp"

namespace slant::calibrate {

struct CollectOptions {
  int step_stride = 8;                // every n-th step
  double max_scan_angle_rad = 60.0 * kDegToRad;  // |alpha| from the front
  // Scans whose attitude turns more than this within the sweep (a heading
  // jump at a waypoint) are left out: their poses are interpolated across it.
  double max_turn_in_scan_rad = 3.0 * kDegToRad;
  // Longer recordings keep every 2nd, 4th, ... scan to stay within this.
  std::size_t max_rays = 400'000;
  // How far past a scan's last ray the navigation must reach before its rays are placed.
  std::int64_t nav_lead_ns = 100'000'000;
  // Each ray takes the attitude stamped this much after its own time (the
  // navigation's attitude taken as that much older than its stamp, as
  // [pipeline] nav_time_offset_ms). The turn test above uses the stamps as
  // they are, so that every offset keeps the same scans.
  std::int64_t attitude_offset_ns = 0;
};

struct RayCounters {
  std::uint64_t scans = 0;               // intact scans in the recording
  std::uint64_t scans_without_returns = 0;  // no usable return among the chosen steps
  std::uint64_t scans_without_nav = 0;   // no pose for their rays
  std::uint64_t scans_turning = 0;       // left out: the attitude turned within the sweep
  std::uint64_t scans_thinned = 0;       // left out to stay within max_rays
  std::uint64_t scans_rejected = 0;      // damaged scans the SCIP parser rejected
  std::uint64_t nav_samples = 0;
  std::uint64_t nav_datagrams = 0;
  std::uint64_t nav_dropped = 0;
  std::uint64_t damaged_regions = 0;     // of the recording
  int scan_stride = 1;                   // every n-th scan kept
};

struct RayCollection {
  std::vector<GroundRay> rays;
  std::vector<GroundRay> mirror_rays;  // every return by way of the configured mirror
  RayCounters counters;
};

// One line about a problem met in the recording (damage, a rejected scan).
using ProblemHandler = std::function<void(const std::string& line)>;

// Reads the open recording from its start. `config` gives the scanner's timing
// (transfer delay), the accepted navigation sources and timeout, the self-hit
// mask and the maximum range; the rays are kept as step + range, so the
// result does not depend on the configured mount.
RayCollection collect_ground_rays(slog::Reader& reader, const Config& config,
                                  const CollectOptions& options = {},
                                  const ProblemHandler& on_problem = {});

}  // namespace slant::calibrate
