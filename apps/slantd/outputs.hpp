#pragma once
// What the daemon tells the flight computer, made from the pipeline's state:
// pure conversions into the MAVLink message structs (no I/O, no allocation).
#include <cstdint>

#include "slant/boxes.hpp"
#include "slant/gate.hpp"
#include "slant/height.hpp"
#include "slant/mavlink/messages.hpp"
#include "slant/nav_buffer.hpp"
#include "slant/pipeline.hpp"

namespace slant::daemon {

// DISTANCE_SENSOR range of the height: the floor is what the method can
// resolve near the ground, the ceiling the highest height at which the centre
// ray still reaches the ground (max_range * sin kappa).
struct HeightRange {
  std::uint16_t min_cm = 10;
  std::uint16_t max_cm = 624;
};
HeightRange height_range(double kappa_rad, double max_range_m);

// MAVLink covariance [cm^2] of a standard uncertainty [m]: 255 = unknown
// (sigma 0, NaN), at most 254, at least 1.
std::uint8_t covariance_cm2(double sigma_m);

// DISTANCE_SENSOR signal quality [%] of a height with standard uncertainty
// sigma_m: 100 up to 0.02 m, then falling linearly in log(sigma) to 10 at
// 0.5 m and beyond (0.1 m gives 55). A known sigma never gives 1, which both
// autopilots read as an invalid reading; 0 ("unknown") when sigma is not
// estimated (0 or NaN), as covariance_cm2 gives 255 then.
std::uint8_t signal_quality_pct(double sigma_m);

// Distance along the body z axis from the body origin to flat ground height_m
// below it: height / cos(tilt), where cos(tilt) is R(2,2) of the body-to-NED
// rotation. This is what a rangefinder fixed to the body looking straight down
// (PITCH_270) would read; both autopilots multiply it by the same cos(tilt)
// to get the height back. NaN when the body z axis does not point down.
double body_z_distance_m(double height_m, const Eigen::Quaterniond& q_ned_body);

// DISTANCE_SENSOR for a valid height measured at host time t_ns with the
// attitude of that scan (laser, PITCH_270): the distance along body z, clamped
// into the range (max + 1, out of range, if body z does not point down);
// signal quality and covariance from the height's sigma.
mavlink::DistanceSensor distance_sensor_message(const HeightEstimate& height,
                                                const Eigen::Quaterniond& q_ned_body,
                                                std::int64_t t_ns, const HeightRange& range,
                                                std::uint8_t id = 0);

// Milliseconds / microseconds of the host monotonic clock (time since boot,
// as MAVLink's time_boot_ms means for a companion computer).
inline std::uint32_t boot_ms(std::int64_t t_ns) {
  return static_cast<std::uint32_t>(static_cast<std::uint64_t>(t_ns / 1'000'000));
}
inline std::uint64_t boot_us(std::int64_t t_ns) {
  return static_cast<std::uint64_t>(t_ns / 1000);
}

// OBSTACLE_DISTANCE from the boxes: 72 sectors of 5 deg, sector 0 straight
// ahead, clockwise seen from above (body FRD, horizontal). A sector holds the
// horizontal distance to the nearest box footprint it overlaps. A box is an
// obstacle at the aircraft's altitude if its vertical extent comes within
// vertical_margin_m of it, or if its top is still a lower bound: the tilted
// scan plane sees a standing pillar only up to where it cuts it, so a box
// whose top reaches up to the scan plane over it (less top_tolerance_m) may
// reach any height; one the plane passes well above is as tall as it looks.
// Sectors without a box are "no obstacle" (max + 1) where the scanner looks
// (within half_fov_deg of the nose) and unknown (UINT16_MAX) behind.
struct SectorConfig {
  std::uint16_t min_cm = 10;
  std::uint16_t max_cm = 3000;
  double vertical_margin_m = 1.0;
  double top_tolerance_m = 0.3;
  double kappa_rad = 12.0 * 3.14159265358979323846 / 180.0;  // the mount's downward tilt
  double half_fov_deg = 135.0;
};
void obstacle_distance_message(const BoxMerger& boxes, const Pose& pose, std::int64_t t_ns,
                               const SectorConfig& config, mavlink::ObstacleDistance& out);

// Heading of the body x axis from north, clockwise [rad].
double yaw_of(const Eigen::Quaterniond& q_ned_body);

mavlink::ObstacleBox box_message(const Box& box, std::int64_t t_ns, std::uint16_t count,
                                 std::uint8_t flags);

// The gate for SLANT_GATE, from the gate the configured method reports.
// kTracker: the pipeline's gate tracker (states, pillar bases, waypoint)
// as it is. kPaper: the paper's per-scan best pair, tracked here: tentative
// when new, confirmed once seen in confirm_scans scans in a row, passed once
// the aircraft crossed the line between the pillars. Either way the track id
// changes when a different gate (centre more than 1 m away) is reported.
class GateOutput {
 public:
  struct Config {
    int confirm_scans = 20;          // paper method: 0.5 s at 40 Hz
    int full_confidence_hits = 200;  // hits that make confidence 1
  };
  GateOutput() = default;
  explicit GateOutput(const Config& config) : config_(config) {}

  // One processed scan with a pose.
  void update(const ScanResult& r, GateMethod method);
  bool has_gate() const { return state_ != mavlink::GateState::kNone; }
  mavlink::GateState state() const { return state_; }
  // The message; pillar feet of the paper's gate from the bottoms of its boxes.
  mavlink::Gate message(const BoxMerger& boxes) const;
  std::uint16_t track_id() const { return track_id_; }
  std::uint32_t left_id() const { return left_id_; }
  std::uint32_t right_id() const { return right_id_; }
  const Eigen::Vector3d& center_ned() const { return center_ned_; }
  double width_m() const { return width_m_; }
  int hits() const { return hits_; }

 private:
  void track(const Eigen::Vector3d& center_ned);
  void update_paper(const ScanResult& r);

  Config config_;
  mavlink::GateState state_ = mavlink::GateState::kNone;
  std::uint16_t track_id_ = 0;
  std::uint32_t left_id_ = 0, right_id_ = 0;
  Eigen::Vector3d left_ned_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d right_ned_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d center_ned_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d normal_ne_ = Eigen::Vector2d::UnitX();
  double width_m_ = 0.0;
  int hits_ = 0;
  Eigen::Vector3d waypoint_ned_ = Eigen::Vector3d::Zero();
  double approach_yaw_rad_ = 0.0;
  bool feet_from_boxes_ = false;
  std::int64_t t_ns_ = 0;
  // Paper method.
  int seen_in_row_ = 0;
  double last_along_m_ = 0.0;  // aircraft along the passage direction, from the gate line
  bool have_along_ = false;
};

}  // namespace slant::daemon
