#include "slant/gate_tracker.hpp"

#include <cmath>

#include "slant/geometry.hpp"

namespace slant {

const char* to_string(GateState s) {
  switch (s) {
    case GateState::kNone: return "none";
    case GateState::kTentative: return "tentative";
    case GateState::kConfirmed: return "confirmed";
    case GateState::kPassed: return "passed";
  }
  return "?";
}

// Grid cells a little over twice the joining distance wide: the stacks closer
// to a spot than that distance are in the 2 x 2 cells nearest to it (the cell
// and its neighbours on the spot's side), whatever the rounding.
double GateTracker::grid_scaled(double v, double join_m) { return v / (2.002 * join_m); }

std::int32_t GateTracker::grid_floor(double q) {
  const auto i = static_cast<std::int32_t>(q);  // |q| < 2^31: coordinates are bounded
  return q < static_cast<double>(i) ? i - 1 : i;
}

// A cell's list, by its coordinates modulo the grid's side: cells that far
// apart share a list, which costs only a distance test more.
std::size_t GateTracker::grid_index(std::int32_t x, std::int32_t y) {
  return (static_cast<std::size_t>(static_cast<std::uint32_t>(x) & (kGridSide - 1)) << kGridSideBits) |
         (static_cast<std::uint32_t>(y) & (kGridSide - 1));
}

void GateTracker::grid_insert(int k, double join_m) {
  if (grid_full_) return;
  const Pillar& p = pillars_[static_cast<std::size_t>(k)];
  const auto ks = static_cast<std::size_t>(k);
  grid_x_[ks] = grid_floor(grid_scaled(p.center_ne.x(), join_m));
  grid_y_[ks] = grid_floor(grid_scaled(p.center_ne.y(), join_m));
  const std::size_t c = grid_index(grid_x_[ks], grid_y_[ks]);
  if (grid_stamps_[c] != grid_stamp_) {
    grid_stamps_[c] = grid_stamp_;
    grid_heads_[c] = -1;
  }
  grid_next_[ks] = grid_heads_[c];
  grid_heads_[c] = k;
}

void GateTracker::grid_move(int k, double join_m) {
  if (grid_full_) return;
  const Pillar& p = pillars_[static_cast<std::size_t>(k)];
  const auto ks = static_cast<std::size_t>(k);
  if (grid_floor(grid_scaled(p.center_ne.x(), join_m)) == grid_x_[ks] &&
      grid_floor(grid_scaled(p.center_ne.y(), join_m)) == grid_y_[ks]) {
    return;
  }
  const std::size_t c = grid_index(grid_x_[ks], grid_y_[ks]);
  for (std::int32_t* link = &grid_heads_[c]; *link >= 0; link = &grid_next_[static_cast<std::size_t>(*link)]) {
    if (*link == k) {
      *link = grid_next_[ks];
      break;
    }
  }
  grid_insert(k, join_m);
}

int GateTracker::gather_pillars(const BoxMerger& boxes, std::int64_t scan) {
  int n = 0;
  if (++grid_stamp_ == 0) {  // stamps wrapped: clear them once
    grid_stamps_.fill(0);
    grid_stamp_ = 1;
  }
  grid_full_ = false;
  const double join_m = 2.0 * config_.pillar_width_m + 0.1;
  const auto slots = static_cast<std::size_t>(boxes.capacity());
  if (cores_.size() < slots) {
    cores_.resize(slots);
    pillars_.resize(slots);
    grid_next_.resize(slots);
    grid_x_.resize(slots);
    grid_y_.resize(slots);
  }
  for (int i = 0; i < boxes.size(); ++i) {
    const Box& b = boxes[i];
    if (b.hits < 2) continue;
    CachedCore& cached = cores_[static_cast<std::size_t>(boxes.slot(i))];
    if (cached.revision != b.revision) {
      cached.core = pillar_core(b, config_.pillar_width_m);
      cached.revision = b.revision;
      // The 2 x 2 grid cells nearest to its spot: only stacks there can be
      // within joining distance. A spot no cell can hold (not finite, or
      // farther than any field) has none.
      const Eigen::Vector2d& c = cached.core.center_ne;
      cached.in_grid = std::abs(c.x()) < 1e6 && std::abs(c.y()) < 1e6 && join_m > 1e-3;
      if (cached.in_grid) {
        const double qx = grid_scaled(c.x(), join_m);
        const double qy = grid_scaled(c.y(), join_m);
        cached.x0 = grid_floor(qx);
        cached.y0 = grid_floor(qy);
        if (qx - cached.x0 < 0.5) --cached.x0;
        if (qy - cached.y0 < 0.5) --cached.y0;
      }
    }
    const PillarCore& core = cached.core;
    if (!core.ok || core.footprint_m > config_.max_footprint_m) continue;
    // Join the first stack (in the order they were started) at the same spot,
    // or start one; from a spot no cell holds on, the stacks are searched one
    // by one.
    if (!cached.in_grid) grid_full_ = true;
    int first = -1;
    if (grid_full_) {
      for (int k = 0; k < n && first < 0; ++k) {
        if ((pillars_[static_cast<std::size_t>(k)].center_ne - core.center_ne).norm() < join_m) first = k;
      }
    } else {
      const std::int32_t x0 = cached.x0, y0 = cached.y0;
      for (std::int32_t x = x0; x <= x0 + 1; ++x) {
        for (std::int32_t y = y0; y <= y0 + 1; ++y) {
          const std::size_t c = grid_index(x, y);
          for (int k = grid_stamps_[c] == grid_stamp_ ? grid_heads_[c] : -1; k >= 0;
               k = grid_next_[static_cast<std::size_t>(k)]) {
            if ((first < 0 || k < first) &&
                (pillars_[static_cast<std::size_t>(k)].center_ne - core.center_ne).norm() < join_m) {
              first = k;
            }
          }
        }
      }
    }
    Pillar* p = first >= 0 ? &pillars_[static_cast<std::size_t>(first)] : nullptr;
    if (p == nullptr) {
      p = &pillars_[static_cast<std::size_t>(n)];
      *p = Pillar{b.id, core.center_ne, core.min_d, core.max_d, core.footprint_m, core.base_lift_m, core.lift_m, core.hits, core.scans,
                  b.last_scan};
      grid_insert(n, join_m);
      ++n;
      continue;
    }
    const double w = static_cast<double>(core.hits) / (p->hits + core.hits);
    p->center_ne += w * (core.center_ne - p->center_ne);
    p->id = std::min(p->id, b.id);
    p->top_d = std::min(p->top_d, core.min_d);
    p->bottom_d = std::max(p->bottom_d, core.max_d);
    p->footprint_m = std::max(p->footprint_m, core.footprint_m);
    p->base_lift_m = std::min(p->base_lift_m, core.base_lift_m);
    p->lift_m = std::max(p->lift_m, core.lift_m);
    p->hits += core.hits;
    p->core_scans += core.scans;
    p->last_scan = std::max(p->last_scan, b.last_scan);
    grid_move(first, join_m);  // its centre moved
  }
  // Keep the stacks that look like a pillar standing on the ground.
  int kept = 0;
  for (int k = 0; k < n; ++k) {
    const Pillar& p = pillars_[static_cast<std::size_t>(k)];
    const bool ok = p.hits >= config_.min_core_hits && p.core_scans >= config_.min_core_scans &&
                    p.bottom_d - p.top_d >= config_.min_core_extent_m && p.lift_m >= config_.min_core_lift_m &&
                    scan - p.last_scan <= config_.max_scans_unseen && p.base_lift_m <= config_.max_base_m;
    if (ok) pillars_[static_cast<std::size_t>(kept++)] = p;
  }
  return kept;
}

const TrackedGate& GateTracker::update(const BoxMerger& boxes, const Eigen::Vector3d& aircraft_ned, const Eigen::Vector2d& approach_in,
                                       std::int64_t scan, std::int64_t t_ns) {
  Eigen::Vector2d approach = approach_in.norm() > 1e-6 ? approach_in.normalized() : Eigen::Vector2d::UnitX();
  const Eigen::Vector2d here = aircraft_ned.head<2>();

  // A passed gate is reported for a while, then the search starts again.
  if (gate_.state == GateState::kPassed) {
    if (static_cast<double>(t_ns - passed_at_ns_) * 1e-9 < config_.passed_hold_s) return gate_;
    gate_ = TrackedGate{};
  }

  const int n = gather_pillars(boxes, scan);
  const double lo = config_.distance_m * (1.0 - config_.tolerance);
  const double hi = config_.distance_m * (1.0 + config_.tolerance);
  const double cos_facing = std::cos(config_.max_facing_deg * kDegToRad);

  TrackedGate best;
  best.candidates = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const Pillar& a = pillars_[static_cast<std::size_t>(i)];
      const Pillar& b = pillars_[static_cast<std::size_t>(j)];
      const Eigen::Vector2d between = b.center_ne - a.center_ne;
      const double width = between.norm();
      if (width < lo || width > hi) continue;
      Eigen::Vector2d normal(-between.y(), between.x());
      normal /= width;
      if (normal.dot(approach) < 0) normal = -normal;
      if (normal.dot(approach) < cos_facing) continue;  // its line does not face us
      const Eigen::Vector2d center = 0.5 * (a.center_ne + b.center_ne);
      const Eigen::Vector2d to_center = center - here;
      if (to_center.dot(approach) <= 0) continue;  // behind
      const double sideways = std::abs(to_center.x() * approach.y() - to_center.y() * approach.x());
      if (sideways > config_.max_path_offset_m) continue;  // not on our way
      if (have_passed_ && (center - passed_center_.head<2>()).norm() < config_.match_m) continue;
      ++best.candidates;
      const int confidence = a.hits + b.hits;
      if (best.state != GateState::kNone && confidence <= best.confidence) continue;
      const Eigen::Vector2d right_of(-normal.y(), normal.x());  // NE: right of north is east
      const bool a_left = right_of.dot(a.center_ne - b.center_ne) < 0;
      const Pillar& l = a_left ? a : b;
      const Pillar& r = a_left ? b : a;
      const int candidates = best.candidates;
      best = TrackedGate{};
      best.candidates = candidates;
      best.state = GateState::kTentative;
      best.left_id = l.id;
      best.right_id = r.id;
      best.left_ned = Eigen::Vector3d(l.center_ne.x(), l.center_ne.y(), l.bottom_d);
      best.right_ned = Eigen::Vector3d(r.center_ne.x(), r.center_ne.y(), r.bottom_d);
      best.center_ned = 0.5 * (best.left_ned + best.right_ned);
      // The ground under each pillar as the scan that hit its base saw it
      // (the base stood base_lift above that scan's ground): a later scan's
      // plane, fitted to its line far off, can be off there by metres.
      best.ground_d = 0.5 * (l.bottom_d + l.base_lift_m + r.bottom_d + r.base_lift_m);
      best.normal_ne = normal;
      best.width_m = width;
      best.confidence = confidence;
    }
  }

  const bool tracking = gate_.state == GateState::kTentative || gate_.state == GateState::kConfirmed;
  const bool matched =
      tracking && best.state != GateState::kNone && (best.center_ned - gate_.center_ned).head<2>().norm() < config_.match_m;
  if (matched) {
    const GateState state = gate_.state;
    const int held = gate_.scans_held + 1;
    gate_ = best;
    gate_.scans_held = held;
    gate_.state = (state == GateState::kConfirmed || held >= config_.confirm_scans) ? GateState::kConfirmed
                                                                                     : GateState::kTentative;
    scans_unseen_ = 0;
  } else if (gate_.state == GateState::kConfirmed) {
    // A confirmed gate no pair matched is kept while a pillar of it is still
    // seen (the nose turned it off the path), while it is out of view (close
    // by, behind the nose) or missed for a moment. Pillars still well ahead,
    // where the sweep looks, that stay unseen were never a gate's (short
    // posts the scan line has climbed over, a phantom).
    const Eigen::Vector2d to_center = gate_.center_ned.head<2>() - here;
    const bool looked_at = to_center.dot(approach) > cos_facing * to_center.norm();
    bool pillar_seen = false;
    for (int i = 0; i < n && !pillar_seen; ++i) {
      const Eigen::Vector2d& c = pillars_[static_cast<std::size_t>(i)].center_ne;
      pillar_seen = (c - gate_.left_ned.head<2>()).norm() < config_.match_m ||
                    (c - gate_.right_ned.head<2>()).norm() < config_.match_m;
    }
    if (pillar_seen) {
      scans_unseen_ = 0;
    } else if (looked_at) {
      ++scans_unseen_;
    }
    if (scans_unseen_ > config_.max_scans_lost && gate_.normal_ne.dot(to_center) > config_.hold_near_m) {
      gate_ = TrackedGate{};
      last_reported_ = last_passed_;  // what it reported was not a gate
      scans_unseen_ = 0;
    }
  } else if (best.state == GateState::kNone) {
    if (gate_.state == GateState::kTentative) gate_ = TrackedGate{};  // not seen again: dropped
  } else {
    gate_ = best;  // a new tentative gate
    gate_.scans_held = 1;
    if (config_.confirm_scans <= 1) gate_.state = GateState::kConfirmed;
  }
  gate_.candidates = best.candidates;

  if (gate_.state != GateState::kNone) {
    // The fly-through point: the centre, passage_height above the ground there.
    gate_.waypoint_ned = gate_.center_ned;
    gate_.waypoint_ned.z() = gate_.ground_d - config_.passage_height_m;
    gate_.approach_yaw_rad = std::atan2(gate_.normal_ne.y(), gate_.normal_ne.x());
    // Crossed the pillar line: passed.
    if (gate_.state == GateState::kConfirmed && gate_.normal_ne.dot(here - gate_.center_ned.head<2>()) > 0.0) {
      gate_.state = GateState::kPassed;
      passed_at_ns_ = t_ns;
      have_passed_ = true;
      passed_center_ = gate_.center_ned;
      last_passed_ = gate_;
    }
  }
  if (gate_.reported()) last_reported_ = gate_;
  return gate_;
}

}  // namespace slant
