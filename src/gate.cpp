#include "slant/gate.hpp"

#include <algorithm>

namespace slant {

namespace {
// Orders the pair so that "left" is on the left looking along the passage.
GateCandidate oriented(const Box& a, const Box& b, const Eigen::Vector2d& passage) {
  GateCandidate c;
  const Eigen::Vector3d ca = a.centroid();
  const Eigen::Vector3d cb = b.centroid();
  const Eigen::Vector2d right(-passage.y(), passage.x());  // NE: right of north is east
  const bool a_is_left = right.dot((ca - cb).head<2>()) < 0.0;
  const Box& l = a_is_left ? a : b;
  const Box& r = a_is_left ? b : a;
  c.left_id = l.id;
  c.right_id = r.id;
  c.left_ned = l.centroid();
  c.right_ned = r.centroid();
  c.hits = a.hits + b.hits;
  return c;
}

Eigen::Vector2d passage_direction(const Eigen::Vector2d& between, const Eigen::Vector2d& approach) {
  Eigen::Vector2d normal(-between.y(), between.x());
  normal.normalize();
  return normal.dot(approach) < 0.0 ? Eigen::Vector2d(-normal) : normal;
}
}  // namespace

const Gate& GateScorer::score(const BoxMerger& boxes, const Eigen::Vector2d& approach_ne) {
  int n_strong = 0;
  for (int i = 0; i < boxes.size() && n_strong < kMaxStrong; ++i) {
    if (boxes[i].hits >= config_.min_hits) strong_[static_cast<std::size_t>(n_strong++)] = i;
  }
  const double lo = config_.distance_m * (1.0 - config_.tolerance);
  const double hi = config_.distance_m * (1.0 + config_.tolerance);
  Eigen::Vector2d approach = approach_ne;
  if (approach.norm() < 1e-6) approach = Eigen::Vector2d::UnitX();
  approach.normalize();

  gate_.found = false;
  gate_.candidates = 0;
  gate_.n_listed = 0;
  for (int i = 0; i < n_strong; ++i) {
    const Box& a = boxes[strong_[static_cast<std::size_t>(i)]];
    for (int j = i + 1; j < n_strong; ++j) {
      const Box& b = boxes[strong_[static_cast<std::size_t>(j)]];
      const Eigen::Vector2d between = (b.centroid() - a.centroid()).head<2>();
      const double d = between.norm();
      if (d < lo || d > hi) continue;
      ++gate_.candidates;
      const GateCandidate c = oriented(a, b, passage_direction(between, approach));
      // Keep the listed ones sorted by confidence, best first (ties: older boxes first).
      auto& list = gate_.listed;
      int pos = gate_.n_listed;
      while (pos > 0 && list[static_cast<std::size_t>(pos - 1)].hits < c.hits) --pos;
      if (pos >= Gate::kMaxListed) continue;
      const int last = std::min(gate_.n_listed, Gate::kMaxListed - 1);
      for (int k = last; k > pos; --k) list[static_cast<std::size_t>(k)] = list[static_cast<std::size_t>(k - 1)];
      list[static_cast<std::size_t>(pos)] = c;
      gate_.n_listed = std::min(gate_.n_listed + 1, Gate::kMaxListed);
    }
  }
  if (gate_.n_listed > 0) {
    gate_.found = true;
    gate_.best = gate_.listed[0];
    const Eigen::Vector2d between = (gate_.best.right_ned - gate_.best.left_ned).head<2>();
    gate_.center_ned = 0.5 * (gate_.best.left_ned + gate_.best.right_ned);
    gate_.width_m = between.norm();
    gate_.passage_ne = passage_direction(between, approach);
  }
  return gate_;
}

}  // namespace slant
