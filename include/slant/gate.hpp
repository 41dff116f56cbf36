#pragma once
// Step 4 of the method: the gate. Every pair of boxes with at least min_hits
// whose centroids lie distance_m +- tolerance apart (horizontally) is a
// candidate; its confidence is the sum of the two boxes' hits, and the most
// confident candidate is the gate.
#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "slant/boxes.hpp"

namespace slant {

struct GateConfig {
  double distance_m = 6.0;  // pillar spacing
  double tolerance = 0.10;  // relative: 6 m +- 10 %
  int min_hits = 20;        // hit threshold for a box to take part
};

struct GateCandidate {
  std::uint32_t left_id = 0, right_id = 0;
  Eigen::Vector3d left_ned = Eigen::Vector3d::Zero();   // centroids, left/right seen along the passage
  Eigen::Vector3d right_ned = Eigen::Vector3d::Zero();
  int hits = 0;  // confidence
};

struct Gate {
  bool found = false;
  GateCandidate best;
  Eigen::Vector3d center_ned = Eigen::Vector3d::Zero();
  Eigen::Vector2d passage_ne = Eigen::Vector2d::UnitX();  // unit normal of the pillar line, along the approach
  double width_m = 0.0;                                   // horizontal distance between the centroids
  int candidates = 0;                                     // candidates this scan
  // The most confident candidates, best first (for evaluation and logs).
  static constexpr int kMaxListed = 16;
  std::array<GateCandidate, kMaxListed> listed{};
  int n_listed = 0;
};

class GateScorer {
 public:
  explicit GateScorer(const GateConfig& config = {}) : config_(config) {}
  // approach_ne: direction of travel (or heading) of the aircraft, to orient the gate.
  const Gate& score(const BoxMerger& boxes, const Eigen::Vector2d& approach_ne);
  const Gate& gate() const { return gate_; }

 private:
  static constexpr int kMaxStrong = 256;
  GateConfig config_;
  std::array<int, kMaxStrong> strong_{};
  Gate gate_;
};

}  // namespace slant
