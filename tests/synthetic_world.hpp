#pragma once
// A tiny ray caster for the core's known-answer tests: flat ground at a given
// down coordinate plus vertical axis-aligned prisms. Independent of the
// simulator on purpose, so the core is checked against geometry built here.
#include <cmath>
#include <limits>
#include <vector>

#include "slant/geometry.hpp"
#include "slant/nav_buffer.hpp"
#include "slant/scan.hpp"

namespace slant::test {

struct Prism {
  Eigen::Vector3d min_ned, max_ned;
};

struct World {
  double ground_d = 0.0;  // ground plane z (NED down)
  std::vector<Prism> prisms;

  // Range along the unit ray from o, or +inf.
  double cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    double best = std::numeric_limits<double>::infinity();
    if (d.z() > 1e-9) best = (ground_d - o.z()) / d.z();
    for (const Prism& b : prisms) {  // slab test
      double t0 = 0.0, t1 = best;
      bool hit = true;
      for (int k = 0; k < 3 && hit; ++k) {
        if (std::abs(d[k]) < 1e-12) {
          hit = o[k] >= b.min_ned[k] && o[k] <= b.max_ned[k];
          continue;
        }
        double ta = (b.min_ned[k] - o[k]) / d[k];
        double tb = (b.max_ned[k] - o[k]) / d[k];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
        hit = t0 <= t1;
      }
      if (hit && t0 > 0.0 && t0 < best) best = t0;
    }
    return best;
  }

  // One scan taken at a fixed pose (no motion within the sweep).
  Scan scan_from(const Pose& pose, const Mount& mount, std::int64_t t_step0_ns,
                 double max_range_m = 30.0) const {
    Scan s;
    s.first_step = 0;
    s.last_step = kMaxSteps - 1;
    s.count = kMaxSteps;
    s.t_step0_ns = t_step0_ns;
    const RayTable rays(mount);
    const Eigen::Matrix3d r = pose.q_ned_body.toRotationMatrix();
    for (int step = 0; step < kMaxSteps; ++step) {
      const Eigen::Vector3d origin = pose.p_ned + r * rays.origin_body(step);
      const double t = rays.inside_m(step) + cast(origin, r * rays.direction_body(step));
      s.range_mm[static_cast<std::size_t>(step)] =
          t <= max_range_m ? static_cast<std::uint32_t>(std::lround(t * 1000.0))
                           : static_cast<std::uint32_t>(RangeCode::kNoObject);
    }
    return s;
  }
};

inline Prism pillar(double n, double e, double width, double height, double ground_d = 0.0) {
  return Prism{Eigen::Vector3d(n - width / 2, e - width / 2, ground_d - height),
               Eigen::Vector3d(n + width / 2, e + width / 2, ground_d)};
}

// A nav buffer holding a constant pose from t0 to t1 (samples every 20 ms).
inline void fill_nav(NavBuffer& nav, const Pose& pose, std::int64_t t0_ns, std::int64_t t1_ns) {
  for (std::int64_t t = t0_ns; t <= t1_ns; t += 20'000'000) {
    nav.add(AttitudeSample{t, pose.q_ned_body});
    nav.add(PositionSample{t, pose.p_ned, pose.v_ned});
  }
}

}  // namespace slant::test
