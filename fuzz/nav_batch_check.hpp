#pragma once
// What every navigation fuzz target holds a decoded batch to: counts within
// the batch, unit quaternions, finite positions within the plausibility limit.
#include <cmath>
#include <cstddef>
#include <cstdlib>

#include "slant/mavlink/nav_decoder.hpp"

inline void check_nav_batch(const slant::mavlink::NavBatch& b, const slant::mavlink::NavDecoderConfig& c) {
  if (b.attitude_count < 0 || b.attitude_count > slant::mavlink::NavBatch::kCapacity) std::abort();
  if (b.position_count < 0 || b.position_count > slant::mavlink::NavBatch::kCapacity) std::abort();
  for (int i = 0; i < b.attitude_count; ++i) {
    const auto& q = b.attitude[static_cast<std::size_t>(i)].q_ned_body;
    if (!std::isfinite(q.norm()) || std::abs(q.norm() - 1.0) > 1e-6) std::abort();
  }
  for (int i = 0; i < b.position_count; ++i) {
    const auto& p = b.position[static_cast<std::size_t>(i)];
    if (!p.p_ned.allFinite() || !p.v_ned.allFinite()) std::abort();
    if (p.p_ned.cwiseAbs().maxCoeff() > c.max_abs_position_m) std::abort();
  }
}
