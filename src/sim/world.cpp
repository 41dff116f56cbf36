#include "slant/sim/world.hpp"

#include <algorithm>
#include <cmath>

#include "slant/sim/random.hpp"

namespace slant::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr std::uint64_t kTerrainStream = 3;
constexpr double kMinMarchStep_m = 0.1;  // under a grid cell: thinner crests may be stepped over
constexpr int kMaxMarchSteps = 4000;
constexpr int kRefinements = 40;

// Clips [t_min, t_max] to where o + t*u lies within [lo, hi] on one axis.
bool clip_slab(double o, double u, double lo, double hi, double& t_min, double& t_max) {
  if (std::abs(u) < 1e-15) return o >= lo && o <= hi;
  double t0 = (lo - o) / u;
  double t1 = (hi - o) / u;
  if (t0 > t1) std::swap(t0, t1);
  t_min = std::max(t_min, t0);
  t_max = std::min(t_max, t1);
  return t_min <= t_max;
}

// First t >= 0 on the sphere, or kNoHit.
double intersect_sphere(const Eigen::Vector3d& c, double r, const Eigen::Vector3d& o,
                        const Eigen::Vector3d& u) {
  const Eigen::Vector3d w = o - c;
  const double b = w.dot(u);
  const double cc = w.squaredNorm() - r * r;
  if (cc <= 0.0) return 0.0;  // inside
  const double disc = b * b - cc;
  if (disc < 0.0) return kNoHit;
  const double t = -b - std::sqrt(disc);
  return t >= 0.0 ? t : kNoHit;
}

}  // namespace

Ground::Ground(const GroundSpec& spec, std::uint64_t seed) {
  const double slope = std::tan(spec.slope_deg * kDegToRad);
  grad_n_ = slope * std::cos(spec.slope_dir_deg * kDegToRad);
  grad_e_ = slope * std::sin(spec.slope_dir_deg * kDegToRad);
  if (spec.roughness_m > 0.0) make_rough_field(spec.roughness_m, seed);
  // Patches after the field: their level is the base ground at their centre.
  for (const PlatformSpec& ps : spec.platforms) {
    Patch p;
    Primitive& f = p.prism;
    f.center_n = ps.center[0];
    f.center_e = ps.center[1];
    f.cos_yaw = std::cos(ps.yaw_deg * kDegToRad);
    f.sin_yaw = std::sin(ps.yaw_deg * kDegToRad);
    f.half_x = 0.5 * ps.size[0];
    f.half_y = 0.5 * ps.size[1];
    const double radius = std::hypot(f.half_x, f.half_y);
    const double centre_m = base_height_m(f.center_n, f.center_e);
    const double low_m = plane_height_m(f.center_n, f.center_e) - std::hypot(grad_n_, grad_e_) * radius - bound_m_;
    p.level_m = centre_m + ps.height_m;
    p.raised = ps.height_m > 0.0;
    f.d_top = -p.level_m;
    f.d_bottom = -low_m;
    if (!p.raised)
      ditch_depth_bound_m_ = std::max(ditch_depth_bound_m_, -ps.height_m + 2.0 * (centre_m - low_m));
    patches_.push_back(p);
  }
}

void Ground::make_rough_field(double roughness_m, std::uint64_t seed) {

  // Wave vectors on the lattice of the period; distinct (and not opposite), so
  // that the K sinusoids are uncorrelated and the field's variance is K a^2 / 2.
  Rng rng(seed, kTerrainStream);
  std::array<std::array<int, 2>, kWaves> k_index{};
  std::array<double, kWaves> phase{};
  for (int w = 0; w < kWaves; ++w) {
    for (int attempt = 0; attempt < 1000; ++attempt) {
      const double wavelength_m = 1.5 + 2.5 * rng.uniform();
      const double heading = 2.0 * kPi * rng.uniform();
      const int i = static_cast<int>(std::lround(kPeriod_m / wavelength_m * std::cos(heading)));
      const int j = static_cast<int>(std::lround(kPeriod_m / wavelength_m * std::sin(heading)));
      bool fresh = i != 0 || j != 0;
      for (int v = 0; v < w && fresh; ++v) {
        const auto& o = k_index[static_cast<std::size_t>(v)];
        fresh = !((o[0] == i && o[1] == j) || (o[0] == -i && o[1] == -j));
      }
      if (fresh) {
        k_index[static_cast<std::size_t>(w)] = {i, j};
        break;
      }
    }
    phase[static_cast<std::size_t>(w)] = 2.0 * kPi * rng.uniform();
  }
  const double amplitude = roughness_m * std::sqrt(2.0 / kWaves);
  grid_.assign(static_cast<std::size_t>(kCells) * kCells, 0.0f);
  // sin(a + b) = sin a cos b + cos a sin b: one table per axis and wave, then
  // two products per cell. The angles are whole lattice steps, so exactly periodic.
  std::vector<double> sin_r(kCells), cos_r(kCells), sin_c(kCells), cos_c(kCells);
  for (int w = 0; w < kWaves; ++w) {
    const auto& k = k_index[static_cast<std::size_t>(w)];
    for (int x = 0; x < kCells; ++x) {
      const std::size_t ux = static_cast<std::size_t>(x);
      const double a_r = 2.0 * kPi * static_cast<double>((k[0] * x) % kCells) / kCells +
                         phase[static_cast<std::size_t>(w)];
      const double a_c = 2.0 * kPi * static_cast<double>((k[1] * x) % kCells) / kCells;
      sin_r[ux] = std::sin(a_r);
      cos_r[ux] = std::cos(a_r);
      sin_c[ux] = std::sin(a_c);
      cos_c[ux] = std::cos(a_c);
    }
    for (std::size_t r = 0; r < static_cast<std::size_t>(kCells); ++r)
      for (std::size_t c = 0; c < static_cast<std::size_t>(kCells); ++c)
        grid_[r * kCells + c] += static_cast<float>(
            amplitude * (sin_r[r] * cos_c[c] + cos_r[r] * sin_c[c]));
  }
  // Bilinear interpolation stays within its corners and its slope within the
  // steepest cell edge: exact bounds for the marching below.
  double max_dn = 0.0, max_de = 0.0;
  for (int r = 0; r < kCells; ++r)
    for (int c = 0; c < kCells; ++c) {
      const double h = grid_[static_cast<std::size_t>(r) * kCells + static_cast<std::size_t>(c)];
      const double hn =
          grid_[static_cast<std::size_t>((r + 1) % kCells) * kCells + static_cast<std::size_t>(c)];
      const double he =
          grid_[static_cast<std::size_t>(r) * kCells + static_cast<std::size_t>((c + 1) % kCells)];
      bound_m_ = std::max(bound_m_, std::abs(h));
      max_dn = std::max(max_dn, std::abs(hn - h));
      max_de = std::max(max_de, std::abs(he - h));
    }
  slope_bound_ = std::hypot(max_dn, max_de) / kCell_m;
}

double Ground::roughness_m(double n, double e) const {
  if (grid_.empty()) return 0.0;
  const double x = n / kCell_m, y = e / kCell_m;
  const double fx = std::floor(x), fy = std::floor(y);
  const double wx = x - fx, wy = y - fy;
  // Wrap into the period (kCells is a power of two; two's complement masks negatives right).
  constexpr std::int64_t kMask = kCells - 1;
  const std::int64_t r0 = static_cast<std::int64_t>(fx) & kMask;
  const std::int64_t c0 = static_cast<std::int64_t>(fy) & kMask;
  const std::int64_t r1 = (r0 + 1) & kMask;
  const std::int64_t c1 = (c0 + 1) & kMask;
  const float* g = grid_.data();
  const double h00 = g[r0 * kCells + c0], h01 = g[r0 * kCells + c1];
  const double h10 = g[r1 * kCells + c0], h11 = g[r1 * kCells + c1];
  return (1.0 - wx) * ((1.0 - wy) * h00 + wy * h01) + wx * ((1.0 - wy) * h10 + wy * h11);
}

bool Ground::Patch::contains(double n, double e) const {
  const double dn = n - prism.center_n, de = e - prism.center_e;
  return std::abs(dn * prism.cos_yaw + de * prism.sin_yaw) <= prism.half_x &&
         std::abs(-dn * prism.sin_yaw + de * prism.cos_yaw) <= prism.half_y;
}

double Ground::height_m(double n, double e) const {
  const double base = base_height_m(n, e);
  for (const Patch& p : patches_)
    if (p.contains(n, e)) return p.raised ? std::max(base, p.level_m) : std::min(base, p.level_m);
  return base;
}

double Ground::lowest_height_m(double n, double e, double radius_m) const {
  return plane_height_m(n, e) - std::hypot(grad_n_, grad_e_) * radius_m - bound_m_ - ditch_depth_bound_m_;
}

double Ground::intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& u, double t_max) const {
  double t = base_intersect(o, u, t_max);
  for (const Patch& p : patches_) {
    if (p.raised) {
      t = std::min(t, intersect_box(p.prism, o, u));
    } else if (t != kNoHit && p.contains(o.x() + t * u.x(), o.y() + t * u.y())) {
      // The ray went below the base ground inside the ditch: it flies on in the
      // void until the floor or the far wall (where it leaves the footprint).
      const double t_floor = u.z() > 1e-12 ? (-p.level_m - o.z()) / u.z() : kNoHit;
      // Leaving the footprint: the exit of the vertical prism around it.
      double t_in = -kNoHit, t_out = kNoHit;
      const Primitive& f = p.prism;
      const double dn = o.x() - f.center_n, de = o.y() - f.center_e;
      const double ox = dn * f.cos_yaw + de * f.sin_yaw, oy = -dn * f.sin_yaw + de * f.cos_yaw;
      const double ux = u.x() * f.cos_yaw + u.y() * f.sin_yaw, uy = -u.x() * f.sin_yaw + u.y() * f.cos_yaw;
      clip_slab(ox, ux, -f.half_x, f.half_x, t_in, t_out);
      clip_slab(oy, uy, -f.half_y, f.half_y, t_in, t_out);
      const double t_hit = std::max(t, std::min(t_floor, t_out));
      t = t_hit <= t_max ? t_hit : kNoHit;
    }
  }
  return t <= t_max ? t : kNoHit;
}

double Ground::base_intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& u, double t_max) const {
  // Height above the plane along the ray: a_plane(t) = a0 - rate * t.
  const double a0 = -o.z() - plane_height_m(o.x(), o.y());
  const double rate = u.z() + grad_n_ * u.x() + grad_e_ * u.y();
  if (grid_.empty()) {
    if (a0 <= 0.0) return 0.0;
    if (rate <= 0.0) return kNoHit;
    const double t = a0 / rate;
    return t <= t_max ? t : kNoHit;
  }
  auto above = [&](double t) {
    return -(o.z() + t * u.z()) - base_height_m(o.x() + t * u.x(), o.y() + t * u.y());
  };
  // Only where the plane is within the field's bound can the ray meet the ground.
  double t_lo = 0.0;
  double t_hi = t_max;
  if (rate > 0.0) {
    t_lo = std::max(0.0, (a0 - bound_m_) / rate);
    t_hi = std::min(t_max, (a0 + bound_m_) / rate);
  } else if (a0 > bound_m_) {
    return kNoHit;
  }
  if (t_lo > t_hi) return kNoHit;
  // March with steps the height cannot change sign within (Lipschitz bound, but
  // at least 0.1 m), then close in on the crossing (Illinois regula falsi).
  const double max_change = std::abs(rate) + slope_bound_ * std::hypot(u.x(), u.y()) + 1e-12;
  double t = t_lo;
  double f = above(t);
  if (f <= 0.0) return t;
  for (int i = 0; i < kMaxMarchSteps && t < t_hi; ++i) {
    const double t_next = std::min(t_hi, t + std::max(f / max_change, kMinMarchStep_m));
    const double f_next = above(t_next);
    if (f_next <= 0.0) {
      double lo = t, hi = t_next, f_lo = f, f_hi = f_next;
      int side = 0;
      for (int j = 0; j < kRefinements && hi - lo > 1e-6; ++j) {
        const double mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        const double f_mid = above(mid);
        if (std::abs(f_mid) < 1e-7) return mid;  // 0.1 um of height: far below the mm output
        if (f_mid > 0.0) {
          lo = mid;
          f_lo = f_mid;
          if (side == -1) f_hi *= 0.5;
          side = -1;
        } else {
          hi = mid;
          f_hi = f_mid;
          if (side == 1) f_lo *= 0.5;
          side = 1;
        }
      }
      return hi;
    }
    t = t_next;
    f = f_next;
  }
  return kNoHit;
}

double intersect_box(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& u) {
  const double dn = o.x() - p.center_n, de = o.y() - p.center_e;
  const double ox = dn * p.cos_yaw + de * p.sin_yaw;
  const double oy = -dn * p.sin_yaw + de * p.cos_yaw;
  const double ux = u.x() * p.cos_yaw + u.y() * p.sin_yaw;
  const double uy = -u.x() * p.sin_yaw + u.y() * p.cos_yaw;
  double t_min = -kNoHit, t_max = kNoHit;
  if (!clip_slab(ox, ux, -p.half_x, p.half_x, t_min, t_max)) return kNoHit;
  if (!clip_slab(oy, uy, -p.half_y, p.half_y, t_min, t_max)) return kNoHit;
  if (!clip_slab(o.z(), u.z(), p.d_top, p.d_bottom, t_min, t_max)) return kNoHit;
  if (t_max < 0.0) return kNoHit;
  return std::max(t_min, 0.0);
}

double intersect_cylinder(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& u) {
  const double dn = o.x() - p.center_n, de = o.y() - p.center_e;
  const double a = u.x() * u.x() + u.y() * u.y();
  const double b = 2.0 * (dn * u.x() + de * u.y());
  const double c = dn * dn + de * de - p.radius * p.radius;
  double t_min = -kNoHit, t_max = kNoHit;
  if (a < 1e-15) {
    if (c > 0.0) return kNoHit;  // vertical ray outside the disc
  } else {
    const double disc = b * b - 4.0 * a * c;
    if (disc < 0.0) return kNoHit;
    const double s = std::sqrt(disc);
    t_min = (-b - s) / (2.0 * a);
    t_max = (-b + s) / (2.0 * a);
  }
  if (!clip_slab(o.z(), u.z(), p.d_top, p.d_bottom, t_min, t_max)) return kNoHit;
  if (t_max < 0.0) return kNoHit;
  return std::max(t_min, 0.0);
}

double intersect_capsule(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& u) {
  // Union of the side of the finite cylinder and the two end spheres: first entry
  // into the union is the first entry into any of them.
  double best = std::min(intersect_sphere(p.a, p.radius, o, u),
                         intersect_sphere(p.a + p.length * p.axis, p.radius, o, u));
  const Eigen::Vector3d w = o - p.a;
  const double w_along = w.dot(p.axis);
  const double u_along = u.dot(p.axis);
  const Eigen::Vector3d w_perp = w - w_along * p.axis;
  const Eigen::Vector3d u_perp = u - u_along * p.axis;
  const double a = u_perp.squaredNorm();
  const double b = 2.0 * w_perp.dot(u_perp);
  const double c = w_perp.squaredNorm() - p.radius * p.radius;
  if (c <= 0.0 && w_along >= 0.0 && w_along <= p.length) return 0.0;  // inside
  if (a > 1e-15) {
    const double disc = b * b - 4.0 * a * c;
    if (disc >= 0.0) {
      const double t = (-b - std::sqrt(disc)) / (2.0 * a);
      const double s = w_along + t * u_along;
      if (t >= 0.0 && s >= 0.0 && s <= p.length) best = std::min(best, t);
    }
  }
  return best;
}

World::World(const Scenario& s) : ground_(s.ground, s.seed), ground_reflectivity_(s.ground.reflectivity) {
  primitives_.reserve(s.objects.size());
  for (const ObjectSpec& o : s.objects) {
    Primitive p;
    p.kind = o.kind;
    p.reflectivity = o.reflectivity;
    if (o.kind == ObjectKind::kWire) {
      p.a = Eigen::Vector3d(o.from[0], o.from[1], o.from[2]);
      const Eigen::Vector3d b(o.to[0], o.to[1], o.to[2]);
      p.length = (b - p.a).norm();
      p.axis = (b - p.a) / p.length;
      p.radius = o.radius_m;
      p.sphere_center = 0.5 * (p.a + b);
      p.sphere_radius = 0.5 * p.length + p.radius;
    } else {
      p.center_n = o.center[0];
      p.center_e = o.center[1];
      double footprint_radius_m = 0.0;
      double height_m = 0.0;
      if (o.kind == ObjectKind::kBox) {
        p.cos_yaw = std::cos(o.yaw_deg * kDegToRad);
        p.sin_yaw = std::sin(o.yaw_deg * kDegToRad);
        p.half_x = 0.5 * o.size[0];
        p.half_y = 0.5 * o.size[1];
        footprint_radius_m = std::hypot(p.half_x, p.half_y);
        height_m = o.size[2];
      } else {
        p.radius = o.radius_m;
        footprint_radius_m = o.radius_m;
        height_m = o.height_m;
      }
      // Stands on the ground (scenario.md): top = ground at the centre + base + height;
      // with base 0 the bottom reaches down to the lowest ground under the footprint.
      const double ground_m = ground_.height_m(p.center_n, p.center_e);
      const double bottom_m =
          o.base_m > 0.0 ? ground_m + o.base_m
                         : std::min(ground_m,
                                    ground_.lowest_height_m(p.center_n, p.center_e,
                                                            footprint_radius_m));
      p.d_top = -(ground_m + o.base_m + height_m);
      p.d_bottom = -bottom_m;
      const double half_h = 0.5 * (p.d_bottom - p.d_top);
      p.sphere_center = Eigen::Vector3d(p.center_n, p.center_e, 0.5 * (p.d_top + p.d_bottom));
      p.sphere_radius = std::hypot(footprint_radius_m, half_h);
    }
    primitives_.push_back(p);
  }
  all_.resize(primitives_.size());
  for (std::size_t i = 0; i < all_.size(); ++i) all_[i] = static_cast<int>(i);
}

void World::select_near(const Eigen::Vector3d& point, double radius_m,
                        std::vector<int>& out) const {
  out.clear();
  for (std::size_t i = 0; i < primitives_.size(); ++i) {
    const Primitive& p = primitives_[i];
    const double reach = radius_m + p.sphere_radius;
    if ((p.sphere_center - point).squaredNorm() <= reach * reach) out.push_back(static_cast<int>(i));
  }
}

double World::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& u, double t_max,
                   const int* active, int active_count, int* hit) const {
  double best = ground_.intersect(o, u, t_max);
  double limit = std::min(best, t_max);
  int what = best <= t_max ? kHitGround : kHitNothing;
  for (int i = 0; i < active_count; ++i) {
    const Primitive& p = primitives_[static_cast<std::size_t>(active[i])];
    // Broad phase: the ray must pass the bounding sphere, and not beyond the best hit.
    const Eigen::Vector3d w = p.sphere_center - o;
    const double along = w.dot(u);
    const double r = p.sphere_radius;
    if (along + r < 0.0 || along - r > limit) continue;
    if (w.squaredNorm() - along * along > r * r) continue;
    double t = kNoHit;
    switch (p.kind) {
      case ObjectKind::kBox: t = intersect_box(p, o, u); break;
      case ObjectKind::kCylinder: t = intersect_cylinder(p, o, u); break;
      case ObjectKind::kWire: t = intersect_capsule(p, o, u); break;
    }
    if (t <= limit) {
      best = t;
      limit = t;
      what = active[i];
    }
  }
  if (hit) *hit = what;
  return best <= t_max ? best : kNoHit;
}

Eigen::Vector3d World::normal_at(int hit, const Eigen::Vector3d& x) const {
  if (hit < 0) {
    // The ground: height up, so the surface is d = -h(n, e).
    constexpr double kDelta = 0.05;
    const double dh_dn = (ground_.height_m(x.x() + kDelta, x.y()) - ground_.height_m(x.x() - kDelta, x.y())) / (2.0 * kDelta);
    const double dh_de = (ground_.height_m(x.x(), x.y() + kDelta) - ground_.height_m(x.x(), x.y() - kDelta)) / (2.0 * kDelta);
    return Eigen::Vector3d(dh_dn, dh_de, 1.0).normalized();
  }
  const Primitive& p = primitives_[static_cast<std::size_t>(hit)];
  if (p.kind == ObjectKind::kWire) {
    const Eigen::Vector3d w = x - p.a;
    const Eigen::Vector3d radial = w - w.dot(p.axis) * p.axis;
    const double r = radial.norm();
    return r > 1e-12 ? Eigen::Vector3d(radial / r) : Eigen::Vector3d(Eigen::Vector3d::UnitZ());
  }
  const double dn = x.x() - p.center_n, de = x.y() - p.center_e;
  // How near the point is to the top or bottom cap vs the side (in metres).
  const double to_cap = std::min(std::abs(x.z() - p.d_top), std::abs(x.z() - p.d_bottom));
  if (p.kind == ObjectKind::kCylinder) {
    const double r = std::hypot(dn, de);
    if (to_cap < std::abs(r - p.radius) || r < 1e-12) return Eigen::Vector3d::UnitZ();
    return Eigen::Vector3d(dn / r, de / r, 0.0);
  }
  // Box: the face the point is nearest to, in the box's own axes.
  const double lx = p.cos_yaw * dn + p.sin_yaw * de;
  const double ly = -p.sin_yaw * dn + p.cos_yaw * de;
  const double to_x = std::abs(std::abs(lx) - p.half_x), to_y = std::abs(std::abs(ly) - p.half_y);
  if (to_cap < to_x && to_cap < to_y) return Eigen::Vector3d::UnitZ();
  if (to_x <= to_y) return Eigen::Vector3d(p.cos_yaw, p.sin_yaw, 0.0);
  return Eigen::Vector3d(-p.sin_yaw, p.cos_yaw, 0.0);
}

double World::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& u, double t_max,
                   int* hit) const {
  return cast(o, u, t_max, all_.data(), static_cast<int>(all_.size()), hit);
}

}  // namespace slant::sim
