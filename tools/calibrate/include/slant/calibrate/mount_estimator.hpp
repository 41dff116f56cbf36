#pragma once
// Mount self-calibration over flat ground.
//
// Every ground return, carried into NED with a mount m,
//   p_ned(m) = p_body + R_ned_body (lever_arm + range * d_b(step; kappa, roll)),
// should lie on one ground plane  d = d0 + slope_n (n - n_ref) + slope_e (e - e_ref).
// The navigation's position and attitude are the reference. The estimator
// minimises the robust (Huber, with rejection of points far off the plane such
// as obstacle hits) squared down-residuals of the returns against that plane
// over the parameters kappa, mount roll, the lever arm's vertical offset and
// the plane, with Gauss-Newton.
//
// Uncertainty: the navigation's attitude error is common to all rays of a
// scan and its neighbours, so the covariance is the cluster-robust (sandwich)
// one over blocks of consecutive scans, not the per-ray one.
//
// Observability: a parameter whose uncertainty the flight leaves above a
// useful bound is not estimated; it keeps its configured value and the result
// says which other parameter it cannot be told apart from. Level flight at one
// height makes kappa look like a shift of the ground; a vertical lever-arm
// offset shows only through the cosine of the tilt; on one straight line the
// mount roll looks like a cross slope of the ground. In GroundModel::kAuto a
// slope that an angle cannot be told apart from is taken as level instead.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "slant/geometry.hpp"

namespace slant::calibrate {

// One laser return chosen as a ground candidate, with the body's pose at its time.
struct GroundRay {
  std::int64_t scan = 0;  // index of its scan in the recording (order of time)
  int step = 0;
  double range_m = 0.0;
  Eigen::Quaterniond q_ned_body = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_ned = Eigen::Vector3d::Zero();  // body origin
};

enum class Param : int {
  kKappa = 0,  // [rad]
  kRoll,       // mount roll about the centre ray [rad]
  kLeverZ,     // lever arm, body z (down) [m]
  kGroundD,    // ground plane: down coordinate at (n_ref, e_ref) [m]
  kSlopeN,     // ground plane: d d / d n (negative: rising toward north)
  kSlopeE,     // ground plane: d d / d e
};
inline constexpr int kParamCount = 6;
const char* to_string(Param p);

enum class GroundModel : std::uint8_t {
  kLevel,   // the ground is level: only its height is estimated
  kSloped,  // the ground's two slopes are estimated too
  kAuto,    // sloped where the flight separates the slopes from the mount angles, else level
};
const char* to_string(GroundModel g);

struct EstimatorOptions {
  bool estimate_lever_z = true;
  GroundModel ground = GroundModel::kAuto;
  // Consecutive scans whose errors are taken as correlated (0.25 s at 40 Hz).
  int scans_per_block = 10;
  // Uncertainties beyond these make a quantity "not observable" in this flight.
  double max_angle_sigma_rad = 0.25 * kDegToRad;
  double max_lever_sigma_m = 0.03;
  // A slope is blamed for an unobservable angle (and taken as level in kAuto)
  // when the two are correlated at least this much.
  double blame_correlation = 0.9;
  // Expected error of a return's height, for the weights: range noise, and the
  // navigation's attitude error times the return's horizontal distance. Only
  // their ratio matters to the estimate; the uncertainty comes from the data.
  double range_sigma_m = 0.02;
  double attitude_sigma_rad = 0.5 * kDegToRad;
  double huber_k = 1.345;  // in units of the robust residual scale (MAD)
  double reject_k = 5.0;   // beyond: not a ground return (weight 0)
  int max_iterations = 60;
  int min_scans = 20;
  int min_rays = 200;
};

enum class ParamState : std::uint8_t {
  kEstimated,
  kNotRequested,   // kept at its configured value on request (lever z off, level ground)
  kNotObservable,  // the flight does not determine it: kept at its configured value
  kAssumedLevel,   // a slope the flight cannot separate from a mount angle: taken as 0
};

struct ParamResult {
  ParamState state = ParamState::kNotRequested;
  double value = 0.0;        // estimate (or the configured / assumed value)
  // 1-sigma, cluster-robust (for one not observable: what it was while free).
  double sigma = 0.0;
  double sigma_per_ray = 0.0;  // 1-sigma if every ray were independent (for comparison)
  Param entangled_with = Param::kGroundD;  // the parameter it could not be told apart from
  double correlation = 0.0;                // ... and their correlation at that point
};

struct EstimateResult {
  bool ok = false;
  std::string message;  // why not, when !ok
  Mount mount;          // the configured mount with the estimated values in
  std::array<ParamResult, kParamCount> params{};
  double n_ref = 0.0, e_ref = 0.0;  // the ground plane's reference point
  // Of the data.
  std::size_t rays = 0;           // candidates given
  std::size_t rays_used = 0;      // with weight > 0 at the end
  std::int64_t scans = 0;         // scans with at least one candidate
  int blocks = 0;                 // independent blocks for the uncertainty
  double residual_rms_m = 0.0;    // of the rays used
  double residual_scale = 0.0;    // robust (MAD) scale, in units of the expected error
  int iterations = 0;             // of the final fit
  bool converged = false;
  double max_tilt_rad = 0.0;                      // largest attitude tilt from level
  double pitch_min_rad = 0.0, pitch_max_rad = 0.0;  // body pitch range
  double height_min_m = 0.0, height_max_m = 0.0;    // body height above the fitted ground

  const ParamResult& operator[](Param p) const { return params[static_cast<std::size_t>(p)]; }
};

// Estimates the mount from ground candidates; `configured` gives the initial
// values, the lever arm's x/y and upside_down. Does not throw for bad data:
// too few rays or scans give ok == false with a message.
EstimateResult estimate_mount(const std::vector<GroundRay>& rays, const Mount& configured,
                              const EstimatorOptions& options = {});

}  // namespace slant::calibrate
