#pragma once
// The simulated scene in the local NED frame: a sloped, optionally rough ground
// and the objects standing on it, with ray casting against all of them.
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "slant/sim/scenario.hpp"

namespace slant::sim {

inline constexpr double kNoHit = std::numeric_limits<double>::infinity();

// One object in ray-casting form. Vertical extents are in NED d (top < bottom).
struct Primitive {
  ObjectKind kind = ObjectKind::kBox;
  Eigen::Vector3d sphere_center = Eigen::Vector3d::Zero();  // bounding sphere
  double sphere_radius = 0.0;
  // box / cylinder
  double center_n = 0.0, center_e = 0.0;
  double cos_yaw = 1.0, sin_yaw = 0.0;
  double half_x = 0.0, half_y = 0.0, radius = 0.0;
  double d_top = 0.0, d_bottom = 0.0;
  // wire (capsule)
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  // unit, from a toward b
  double length = 0.0;
  double reflectivity = 0.8;
};

// Ground height (up, metres above the datum) = plane through (0,0,0) rising
// toward slope_dir + a smooth random height field: a few sinusoids with
// wavelengths of 1.5-4 m, sampled once on a 0.125 m grid that repeats every 64 m
// (the wave vectors are whole multiples of 2 pi / 64 m, so the field is exactly
// periodic) and interpolated bilinearly. The grid keeps ray casting cheap.
// Platforms and ditches (GroundSpec::platforms) are level patches with vertical
// sides on top of that: part of the ground, so the truth height is to their surface.
class Ground {
 public:
  static constexpr int kWaves = 8;
  static constexpr double kPeriod_m = 64.0;
  static constexpr int kCells = 512;  // per side and period (a power of two): 0.125 m
  static constexpr double kCell_m = kPeriod_m / kCells;

  Ground(const GroundSpec& spec, std::uint64_t seed);

  double plane_height_m(double n, double e) const { return grad_n_ * n + grad_e_ * e; }
  double roughness_m(double n, double e) const;
  double base_height_m(double n, double e) const { return plane_height_m(n, e) + roughness_m(n, e); }
  // The surface: the base ground, raised to a platform's top or sunk to a ditch's floor.
  double height_m(double n, double e) const;
  // The field never exceeds this in magnitude.
  double roughness_bound_m() const { return bound_m_; }
  // Lowest ground within `radius_m` of (n, e), or a value below it.
  double lowest_height_m(double n, double e, double radius_m) const;

  // First t in [0, t_max] where origin + t*dir (NED, |dir| = 1) meets the ground, or kNoHit.
  double intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max) const;

 private:
  struct Patch {
    Primitive prism;  // the footprint; raised: a box from the lowest base ground under it to its top
    double level_m;   // the top (platform) or floor (ditch), up
    bool raised;
    bool contains(double n, double e) const;
  };
  void make_rough_field(double roughness_m, std::uint64_t seed);
  double base_intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max) const;
  std::vector<Patch> patches_;
  double ditch_depth_bound_m_ = 0.0;
  double grad_n_ = 0.0, grad_e_ = 0.0;
  std::vector<float> grid_;  // kCells x kCells, row = north index; empty when smooth
  double bound_m_ = 0.0;
  double slope_bound_ = 0.0;  // max |gradient| of the rough field
};

// Ray against one primitive: first t >= 0 (0 when the origin is inside), or kNoHit.
double intersect_box(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& u);
double intersect_cylinder(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& u);
double intersect_capsule(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& u);

class World {
 public:
  explicit World(const Scenario& s);

  const Ground& ground() const { return ground_; }
  const std::vector<Primitive>& primitives() const { return primitives_; }

  // Indices of the primitives whose bounding sphere comes within `radius_m` of `point`,
  // written into `out` (cleared first; reserve primitives().size() to stay allocation-free).
  void select_near(const Eigen::Vector3d& point, double radius_m, std::vector<int>& out) const;

  static constexpr int kHitGround = -1;
  static constexpr int kHitNothing = -2;
  // Truth of returns the simulated sensor makes up (SimScan::hit): a range
  // between two surfaces at a depth edge, and a short return from nothing there.
  static constexpr int kHitMixed = -3;
  static constexpr int kHitSpurious = -4;

  // Nearest hit along origin + t*dir (|dir| = 1) for t in [0, t_max]: distance, or kNoHit.
  // Only the listed primitives are tested (see select_near); the ground always is.
  // `hit`, if given, receives what was hit: a primitive index, kHitGround or kHitNothing.
  double cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
              const int* active, int active_count, int* hit = nullptr) const;
  // Same, against every primitive.
  double cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
              int* hit = nullptr) const;

  // Unit normal of what `hit` names (a primitive index or kHitGround) at the
  // point p on its surface; its sign is arbitrary.
  Eigen::Vector3d normal_at(int hit, const Eigen::Vector3d& p) const;
  // Reflectivity of what `hit` names (the ground's for kHitGround).
  double reflectivity(int hit) const {
    return hit >= 0 ? primitives_[static_cast<std::size_t>(hit)].reflectivity : ground_reflectivity_;
  }

  // True height of a point above the ground directly below it (objects ignored).
  double height_above_ground_m(const Eigen::Vector3d& p_ned) const {
    return -p_ned.z() - ground_.height_m(p_ned.x(), p_ned.y());
  }

 private:
  Ground ground_;
  std::vector<Primitive> primitives_;
  std::vector<int> all_;
  double ground_reflectivity_ = 0.3;
};

}  // namespace slant::sim
