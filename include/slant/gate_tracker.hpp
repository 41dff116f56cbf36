#pragma once
// Beyond the paper: a gate that wires, flags, bumps and decoy pairs cannot
// fool. A box takes part only if its core looks like a pillar — a thin column
// standing on the ground, hit scan after scan, growing upward as the scan line
// climbs it, standing clearly above the ground in the scan that hit it (far
// ahead, attitude noise alone stacks low bumps into a column that looks tall),
// still being hit — and a pair is a gate only if the pillars stand distance_m +-
// tolerance apart, their line faces the approach and the flight path goes
// through it. The gate is tracked over time: tentative, confirmed once it has
// held for confirm_scans, passed once the aircraft has crossed its line.
#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "slant/boxes.hpp"

namespace slant {

struct GateTrackerConfig {
  double distance_m = 6.0;
  double tolerance = 0.10;
  double pillar_width_m = 0.1;       // expected pillar section: the scanner sees the near face
  double max_footprint_m = 0.35;     // a pillar's core is thin
  double max_base_m = 0.6;           // its lowest hit stood this close to its own scan's ground (the
                                     // plane of a later scan, fitted far ahead, can be off there by metres)
  double min_core_extent_m = 0.10;   // its core has grown at least this tall
  double min_core_lift_m = 0.2;      // and a core hit stood this high above its own scan's ground:
                                     // twice the ground split's lift, more than rough ground reaches
  int min_core_hits = 4;
  int min_core_scans = 3;            // distinct scans on the core column
  int max_scans_unseen = 4;          // a pillar ahead is hit scan after scan: not hit for longer, not one
  double max_facing_deg = 45.0;      // pillar line normal vs approach direction (a 6 m gate 45 deg
                                     // off its axis still opens 4.2 m; at the limit velocity noise decides)
  double max_path_offset_m = 2.0;    // gate centre from the flight path, sideways
  int confirm_scans = 2;             // consecutive scans a candidate must hold
  double match_m = 0.5;              // same gate when its centre moved less than this
  int max_scans_lost = 40;           // a confirmed gate looked at this long with neither pillar seen is dropped ...
  double hold_near_m = 3.0;          // ... unless it is this close ahead: then its pillars may be out of view
  double passage_height_m = 3.0;     // waypoint height above the ground at the gate
  double passed_hold_s = 2.0;        // report "passed" this long, then look for the next gate
};

enum class GateState : std::uint8_t { kNone, kTentative, kConfirmed, kPassed };
const char* to_string(GateState s);

struct TrackedGate {
  GateState state = GateState::kNone;
  std::uint32_t left_id = 0, right_id = 0;
  Eigen::Vector3d left_ned = Eigen::Vector3d::Zero();   // pillar cores at their base
  Eigen::Vector3d right_ned = Eigen::Vector3d::Zero();
  Eigen::Vector3d center_ned = Eigen::Vector3d::Zero();
  Eigen::Vector2d normal_ne = Eigen::Vector2d::UnitX();  // passage direction
  double width_m = 0.0;
  int confidence = 0;  // core hits of both pillars
  int scans_held = 0;
  double ground_d = 0.0;  // the ground at the centre (NED down), from under the pillars
  Eigen::Vector3d waypoint_ned = Eigen::Vector3d::Zero();  // fly-through point
  double approach_yaw_rad = 0.0;
  int candidates = 0;  // pairs that passed every test this scan
  bool reported() const { return state == GateState::kConfirmed || state == GateState::kPassed; }
};

class GateTracker {
 public:
  explicit GateTracker(const GateTrackerConfig& config = {}) : config_(config) {}

  // Once per scan, after the boxes were updated.
  const TrackedGate& update(const BoxMerger& boxes, const Eigen::Vector3d& aircraft_ned,
                            const Eigen::Vector2d& approach_ne, std::int64_t scan, std::int64_t t_ns);
  const TrackedGate& gate() const { return gate_; }
  // The last gate reported (confirmed or passed), kept after the search moved
  // on; a confirmed gate dropped as never a gate's is taken back.
  const TrackedGate& last_reported() const { return last_reported_; }

 private:
  // Noise in the scan line's height breaks a pillar into boxes stacked on
  // the same spot; a pillar is such a stack, seen as a whole.
  struct Pillar {
    std::uint32_t id;      // of its oldest box
    Eigen::Vector2d center_ne;
    double top_d, bottom_d;
    double footprint_m;
    double base_lift_m, lift_m;  // the least and the most a core hit stood above its own scan's ground
    int hits, core_scans;
    std::int64_t last_scan;
  };
  // The pillar core of the box in each slot, recomputed only when the box
  // changed (Box::revision): most boxes are not touched by a scan.
  struct CachedCore {
    std::uint64_t revision = 0;  // 0: none (boxes count from 1)
    PillarCore core;
    bool in_grid = false;          // its spot has grid cells
    std::int32_t x0 = 0, y0 = 0;   // the first of the 2 x 2 cells nearest to it
  };
  // The stacks of this scan by where they stand: cells a little over twice
  // the joining distance wide, so a new core meets only the stacks around it.
  static constexpr int kGridSideBits = 5;
  static constexpr std::size_t kGridSide = std::size_t{1} << kGridSideBits;  // lists: side x side
  static double grid_scaled(double v, double join_m);
  static std::int32_t grid_floor(double q);
  static std::size_t grid_index(std::int32_t x, std::int32_t y);
  void grid_insert(int k, double join_m);
  void grid_move(int k, double join_m);
  int gather_pillars(const BoxMerger& boxes, std::int64_t scan);

  GateTrackerConfig config_;
  // Per box slot, sized at the first scan: rough ground makes hundreds of
  // boxes, and a pillar's box must find a place whatever their order.
  std::vector<Pillar> pillars_;
  std::vector<CachedCore> cores_;
  std::array<std::int32_t, kGridSide * kGridSide> grid_heads_{};    // first stack of each list
  std::array<std::uint32_t, kGridSide * kGridSide> grid_stamps_{};  // == grid_stamp_: list in use this scan
  std::vector<std::int32_t> grid_next_, grid_x_, grid_y_;  // per stack
  std::uint32_t grid_stamp_ = 0;
  bool grid_full_ = false;  // a spot no cell holds: the stacks are searched one by one
  TrackedGate gate_;
  TrackedGate last_reported_;
  TrackedGate last_passed_;
  std::int64_t passed_at_ns_ = 0;
  bool have_passed_ = false;
  int scans_unseen_ = 0;  // scans looking at the confirmed gate that saw neither of its pillars
  Eigen::Vector3d passed_center_ = Eigen::Vector3d::Zero();
};

}  // namespace slant
