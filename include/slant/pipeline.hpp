#pragma once
// The whole method behind one object: a decoded scan plus the navigation
// around it in, height + classified points + boxes + gate out.
// Everything is allocated at construction; process() allocates nothing.
#include <array>
#include <cstdint>

#include "slant/boxes.hpp"
#include "slant/gate.hpp"
#include "slant/gate_tracker.hpp"
#include "slant/geometry.hpp"
#include "slant/ground.hpp"
#include "slant/height.hpp"
#include "slant/height_filter.hpp"
#include "slant/nav_buffer.hpp"
#include "slant/scan.hpp"
#include "slant/scan_filter.hpp"
#include "slant/terrain.hpp"

namespace slant {

// How the height is made.
enum class HeightMethod : std::uint8_t {
  kPaper,    // median of the per-ray heights of this scan and the previous scans
  kTerrain,  // ground model below the aircraft (per-scan median where it has no data yet),
             // filtered over time with the vertical velocity
};
const char* to_string(HeightMethod m);

// Which gate the outputs report.
enum class GateMethod : std::uint8_t {
  kPaper,    // the most confident pair of boxes 6 m +- 10 % apart, each scan
  kTracker,  // pillar-shaped cores, geometry, tracked until confirmed
};
const char* to_string(GateMethod m);

// Every threshold of the paper, with the paper's values as defaults.
struct PipelineConfig {
  Mount mount;
  SelfHitMask self_hit;
  HeightConfig height;
  GroundConfig ground;
  BoxConfig boxes;
  GateConfig gate;
  double max_range_m = 30.0;  // returns beyond are not trusted (UTM-30LX DMAX)
  // Beyond the paper. The defaults are what the evaluation (docs/evaluation)
  // shows better; the paper's method stays selectable.
  bool deskew = false;  // pose per step within the sweep instead of one per scan
  // With deskew off: each ray's position moves on from the sweep's middle
  // with the navigation's velocity (9 cm over the 18.8 ms sweep at 5 m/s),
  // its attitude stays the middle's. Every ray keeps the middle's position
  // and attitude errors, so heights relative to the aircraft stay free of
  // them. Off: one pose per scan, as the paper has it.
  bool sweep_motion = true;
  // The navigation's attitude is this much older than its time stamp says (the
  // attitude stamped t describes the vehicle at t - offset): a ray at time t
  // takes the attitude stamped t + offset. slant-calibrate estimates it.
  double nav_time_offset_ms = 0.0;
  HeightMethod height_method = HeightMethod::kTerrain;
  TerrainConfig terrain;
  HeightFilterConfig height_filter;
  // The white error of a per-scan median is learnt from the scans themselves
  // (NoiseEstimate); this is what it is taken to be until then.
  double scan_height_sigma_m = 0.15;
  // Where the ground between the scan line and below is little known, the
  // slope is taken from the terrain the product flies over: level within
  // level_prior_deg (a share level_prior_share of it) or sloped within
  // slope_prior_deg (SlopePrior); the ground seen, as it accumulates, takes over.
  double slope_prior_deg = 5.0;
  double level_prior_deg = 1.0;
  double level_prior_share = 0.5;
  // The ground below, where it was never seen, may differ from the plane of the
  // ground around it (a ditch, a step) by about this.
  double unseen_ground_sigma_m = 0.10;
  // Returns above the regression plane still count as ground for the height
  // (the top of a platform, a step up) where they form a level run at least
  // this long along the scan line: wider than any post, pillar or bump.
  double level_run_min_m = 3.0;
  // A pitch bias of the navigation (or a mount error) moves every return by the
  // same angle; seen at h / tan(kappa) ahead, it is a height error no averaging
  // removes and, at constant height, no data reveals. Its expected size, after
  // levelling and calibration, goes into every claimed sigma: the default is
  // slant-calibrate's own kappa uncertainty on a 12 s flight (0.064 deg).
  double attitude_bias_sigma_deg = 0.065;
  // The scanner's own systematic range error (UTM-30LX: +-30 mm from 0.1 to
  // 10 m, by target colour and incidence), common to every ray: a floor.
  double range_sigma_m = 0.01;
  GateMethod gate_method = GateMethod::kTracker;
  GateTrackerConfig gate_tracker;
  // Mixed pixels and spurious returns removed from each scan first ([prefilter]).
  ScanFilterConfig prefilter;
};

enum class PointClass : std::uint8_t { kGround, kObstacle, kUnclassified };

struct ClassifiedPoint {
  Eigen::Vector3d p_ned;
  std::int16_t step;
  PointClass cls;
};

struct ScanResult {
  std::int64_t scan_index = 0;  // scans processed so far, this one included
  std::int64_t t_ns = 0;        // host time of the middle of the sweep
  PoseStatus pose_status = PoseStatus::kNoAttitude;
  Pose pose;  // at t_ns
  HeightEstimate height;
  GroundPlane plane;
  int n_points = 0;
  int ground_points = 0;
  int obstacle_points = 0;
  std::array<ClassifiedPoint, kMaxSteps> points{};
  Gate gate;             // the paper's gate scorer, every scan
  TrackedGate tracked;   // the gate tracker, every scan
};

// The gate as the configured method reports it (what the links and files carry).
struct ReportedGate {
  bool found = false;
  Eigen::Vector3d left_ned = Eigen::Vector3d::Zero(), right_ned = Eigen::Vector3d::Zero();
  Eigen::Vector3d center_ned = Eigen::Vector3d::Zero();
  Eigen::Vector2d normal_ne = Eigen::Vector2d::UnitX();
  // Where to fly through: the tracker's, passage_height_m above the ground
  // under the pillars; the paper's method, the middle at the present altitude.
  Eigen::Vector3d waypoint_ned = Eigen::Vector3d::Zero();
  double width_m = 0.0;
  int hits = 0;
  int candidates = 0;
};
ReportedGate reported_gate(const ScanResult& r, GateMethod method);

class Pipeline {
 public:
  explicit Pipeline(const PipelineConfig& config = {});

  // Processes one complete scan; scan.t_step0_ns and step_period_ns place its
  // rays in host time, nav must hold the samples around them.
  const ScanResult& process(const Scan& scan, const NavBuffer& nav);

  const ScanResult& result() const { return result_; }
  const BoxMerger& boxes() const { return boxes_; }
  const ScanFilter& prefilter() const { return prefilter_; }
  // The gate of the flight so far: the paper's current best pair, or the
  // tracker's last reported gate (also once passed and no longer reported).
  ReportedGate flight_gate() const;
  const PipelineConfig& config() const { return config_; }

 private:
  PipelineConfig config_;
  std::int64_t nav_offset_ns_;  // config_.nav_time_offset_ms, for every pose lookup
  SlopePrior slope_prior_;      // config_'s slope prior, as tangents
  RayTable rays_;
  void finish_height(ScanResult& r, HeightStatus status_override);
  void add_level_runs(ScanResult& r);
  // A ground point into the model; those on the aircraft's track ahead (within
  // the terrain query's radius of it) also make this scan's track point.
  void add_terrain_point(const Eigen::Vector3d& p_ned, std::int64_t scan);

  ScanFilter prefilter_;
  HeightEstimator height_;
  TerrainGrid terrain_;
  LineProfile lines_;
  double line_lead_m_ = 0.0;  // smoothed horizontal distance to the scan line's track point
  // This scan's ground on the aircraft's track ahead: the part of the line
  // that will pass below (a step narrower than the line moves only it).
  Eigen::Vector2d track_origin_ne_ = Eigen::Vector2d::Zero(), track_heading_ = Eigen::Vector2d::UnitX();
  Eigen::Vector2d track_sum_ne_ = Eigen::Vector2d::Zero();
  double track_sum_d_ = 0.0;
  int track_points_ = 0;
  // The same points' sums across the track (y: signed distance from it), for
  // the line's scatter about a straight line.
  double track_sum_y_ = 0.0, track_sum_yy_ = 0.0, track_sum_yd_ = 0.0, track_sum_dd_ = 0.0;
  // How far the ground departs from a plane at the scale of the terrain query
  // (bumps, furrows, waves of a metre or two), which the plane through the
  // cells below cannot follow: the scatter of each line's track points about
  // a straight line across the track, beyond the reach of the line's own
  // attitude error (an offset and a tilt). Variance, learnt over about the
  // last two seconds of lines.
  double ground_departure_var_ = 0.0;
  int departure_lines_ = 0;
  HeightFilter height_filter_;
  NoiseEstimate scan_noise_;
  // This scan's returns by way of the mirror (the ground right below), depths.
  static constexpr int kMaxMirrorRays = 128;
  std::array<double, kMaxMirrorRays> mirror_d_{};
  int mirror_rays_ = 0;
  // Where and from what the last height measurement came: its common error
  // carries on to the next only from the same source, and over the ground
  // only as far as the terrain cells are the same.
  HeightSource last_height_source_ = HeightSource::kNone;
  Eigen::Vector2d last_height_ne_ = Eigen::Vector2d::Zero();
  bool last_in_shadow_ = false;
  GroundSeparator ground_;
  BoxMerger boxes_;
  GateScorer gate_;
  GateTracker tracker_;
  ScanResult result_;
  std::int64_t scans_ = 0;
};

}  // namespace slant
