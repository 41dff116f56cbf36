#pragma once
// The simulated flight as a sequence of sensor events in arrival order: laser
// scans (ranges as the UTM-30LX would report them) and navigation datagrams.
// Deterministic from the scenario's seed; no allocation per event.
#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "slant/scan.hpp"
#include "slant/sim/random.hpp"
#include "slant/geometry.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/trajectory.hpp"
#include "slant/sim/world.hpp"

namespace slant::sim {

struct TruthPose {
  double n, e, d, roll_deg, pitch_deg, yaw_deg, hag_m;
};

struct SimScan {
  std::int64_t t_step0_ns;       // true time of step 0 (simulation clock, ns)
  std::int64_t t_last_byte_ns;   // when the scan's last byte reaches the host
  std::uint32_t sensor_time_ms;  // 24-bit sensor timestamp (sensor clock, step 0 or rear centre)
  // Steps 0..1080 (only first_step..last_step meaningful); values below DMIN are
  // codes: 1 no object / dropout / beyond max range, 2 too near.
  std::array<std::uint32_t, slant::kMaxSteps> range_mm;
  // What each step's return came from, as truth for classification: a scenario
  // object's index (scenario order), World::kHitGround, or World::kHitNothing
  // where range_mm holds a code (no return, dropout, too near, beyond range),
  // World::kHitMixed for a mixed pixel at a depth edge, World::kHitSpurious for
  // a spurious short return (sensor.mixed_pixel_prob, sensor.spurious_rate).
  std::array<std::int32_t, slant::kMaxSteps> hit;
  // ME intensity of each step, from the return model (sensor.detection_threshold
  // > 0); all 0 without it.
  std::array<std::uint32_t, slant::kMaxSteps> intensity;
  // The last echo of each step, as the multi-echo models (UTM-30LX-EW, HD/ND
  // commands) report it: the farthest surface the beam reached (the soil under
  // grass, the far side of a mixed pixel or of a flag's edge, what lies behind a
  // spurious return), with the first echo's range noise; equal to range_mm
  // where there is one echo. The project's SCIP driver reads the first echo only.
  std::array<std::uint32_t, slant::kMaxSteps> last_range_mm;
  std::array<std::int32_t, slant::kMaxSteps> last_hit;  // its truth, as hit
  TruthPose truth;  // true pose at the middle of the sweep; hag_m above the ground below
};

struct SimNav {
  std::int64_t t_arrival_ns;  // when the datagram arrives (validity time + latency)
  std::uint32_t time_boot_ms;  // simulation clock at validity, ms
  double roll_rad, pitch_rad, yaw_rad;  // with the scenario's nav errors (noise, bias)
  Eigen::Vector3d p_ned, v_ned;
  Eigen::Vector3d rates_frd_rad_s;  // true body rates (roll, pitch, yaw speed), as ATTITUDE has
};

class Simulator {
 public:
  // The simulation clock reads this when the flight starts (room for start-up traffic).
  static constexpr std::int64_t kFlightStartNs = 100'000'000;
  // The sensor's millisecond counter reads this at simulation time 0.
  static constexpr std::uint32_t kSensorTimeAtZeroMs = 5000;
  // From the scan's last step to its last byte at the host (USB transfer, ~3.4 kB).
  static constexpr std::int64_t kTransferNs = 1'000'000;

  // Throws ScenarioError for a scenario that fails validate_scenario().
  explicit Simulator(const Scenario& s);

  enum class Event { kScan, kNav };
  // Next event in arrival-time order; false when the flight is over. Only the output
  // named by `kind` is written.
  bool next(Event& kind, SimScan& scan, SimNav& nav);

  const Scenario& scenario() const { return scenario_; }
  const World& world() const { return world_; }
  const Trajectory& trajectory() const { return trajectory_; }
  // Poses from `o` instead of the scenario's flight (null: the flight).
  void set_pose_override(const PoseOverride* o) { trajectory_.set_override(o); }

  // Totals over the whole flight.
  std::int64_t scan_count() const { return scan_total_; }
  std::int64_t nav_count() const { return nav_total_; }
  // Simulation time at which the flight ends.
  std::int64_t end_ns() const { return end_ns_; }
  // One turn of the mirror in true time (the sensor's clock may run off).
  double turn_period_s() const { return turn_period_s_; }
  // The 24-bit sensor counter at a simulation time.
  std::uint32_t sensor_time_at(std::int64_t t_ns) const;
  // Rays so far whose return (a range value, not a code) came from each object of
  // the scenario, in scenario order: how well the scanner sees each one.
  const std::vector<std::int64_t>& object_hits() const { return object_hits_; }
  // Unit ray of a step in the body frame (FRD), from the mount (after the
  // mirror, for the steps it deflects).
  const Eigen::Vector3d& ray_body(int step) const {
    return ray_body_[static_cast<std::size_t>(step)];
  }
  // The scanner's vibration about the body's roll and pitch axes at flight time
  // t_s (mount.vibration_deg at mount.vibration_hz): in the rays, not in the
  // navigation nor in the truth pose.
  void scanner_vibration(double t_s, double& roll_rad, double& pitch_rad) const;
  // Extra delay of scan `index`'s bytes on the USB link (sensor.usb_jitter_ms).
  std::int64_t usb_delay_ns(std::int64_t index) const;

 private:
  std::int64_t scan_step0_ns(std::int64_t index) const;
  std::int64_t scan_last_byte_ns(std::int64_t index) const;
  std::int64_t nav_valid_ns(std::int64_t index) const;
  std::int64_t nav_arrival_ns(std::int64_t index) const;
  void make_scan(std::int64_t index, SimScan& out);
  void make_nav(std::int64_t index, SimNav& out);

  Scenario scenario_;
  World world_;
  Trajectory trajectory_;
  Rng range_rng_;
  Rng nav_rng_;
  Rng effect_rng_;      // the sensor's effects (mixed pixels, return model, spurious, grass)
  Rng nav_jitter_rng_;  // the navigation's time stamp jitter
  std::array<Eigen::Vector3d, slant::kMaxSteps> ray_lo_body_, ray_hi_body_;  // beam edges
  std::array<Eigen::Vector3d, slant::kMaxSteps> ray_body_;
  // For the steps the mirror deflects: where the ray leaves it (from the
  // scanner, body frame) and the path up to it, part of the range measured.
  std::array<Eigen::Vector3d, slant::kMaxSteps> mirror_offset_body_;
  std::array<double, slant::kMaxSteps> mirror_path_m_{};
  Eigen::Vector3d lever_arm_body_;
  std::vector<int> active_;  // primitives near the current scan; capacity fixed at start
  std::vector<std::int64_t> object_hits_;
  double turn_period_s_ = 0.025;
  std::int64_t latency_ns_ = 0;
  std::int64_t end_ns_ = 0;
  std::int64_t scan_total_ = 0, nav_total_ = 0;
  std::int64_t next_scan_ = 0, next_nav_ = 0;
};

}  // namespace slant::sim
