#pragma once
// The mirror's own calibration over flat ground, after the mount's.
//
// The returns by way of the mirror, carried into NED with the fitted mount and
// a mirror m, should lie on the ground plane the mount's fit found from the
// other returns. The estimator minimises their robust (Huber, with rejection)
// squared down-residuals against that plane over the mirror's range (where it
// sits along the middle step's ray: a wrong one is a height offset of about
// the same size) and its two tilts (seen only through the attitude's changes:
// a vertical ray's length changes with its tilt to second order, so they need
// sway and are often not observable), with Gauss-Newton and the same
// cluster-robust uncertainty as the mount's. The plane's own uncertainty adds
// to the range's.
#include <string>
#include <vector>

#include "slant/calibrate/mount_estimator.hpp"

namespace slant::calibrate {

struct MirrorParam {
  bool estimated = false;  // else: not observable, the configured value kept
  double value = 0.0;      // [m] or [rad]
  double sigma = 0.0;      // 1-sigma (for one not observable: what it was while free)
};

struct MirrorEstimate {
  bool ok = false;
  std::string message;  // why not, when !ok
  MirrorParam range_m, tilt_forward_rad, tilt_right_rad;
  std::size_t rays = 0, rays_used = 0;
  double residual_rms_m = 0.0;
  Mirror mirror;  // the configured mirror with the estimated values in
};

// `mount_fit` is the mount's estimate (its mount and ground plane); its
// mount's mirror is the configured one, the starting point.
MirrorEstimate estimate_mirror(const std::vector<GroundRay>& mirror_rays, const EstimateResult& mount_fit,
                               const EstimatorOptions& options = {});

}  // namespace slant::calibrate
