#include "slant/terrain.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace slant {

namespace {
// floor() to the cell index, without the library call (the grid's hot path):
// exact for |v| < 2^31.
std::int32_t floor_index(double v) {
  const auto i = static_cast<std::int32_t>(v);
  return i - (static_cast<double>(i) > v ? 1 : 0);
}

std::int64_t key_of(std::int32_t ix, std::int32_t iy) {
  return static_cast<std::int64_t>((static_cast<std::uint64_t>(static_cast<std::uint32_t>(ix)) << 32) |
                                   static_cast<std::uint32_t>(iy));
}
}  // namespace

TerrainGrid::TerrainGrid(const TerrainConfig& config) : config_(config) {
  int side = 1;
  while (side < config_.cells_per_side) side <<= 1;
  config_.cells_per_side = side;
  mask_ = side - 1;
  cells_.resize(static_cast<std::size_t>(side) * static_cast<std::size_t>(side));
}

void TerrainGrid::clear() {
  for (Cell& c : cells_) c = Cell{};
}

std::size_t TerrainGrid::slot(std::int32_t ix, std::int32_t iy) const {
  return static_cast<std::size_t>(ix & mask_) * static_cast<std::size_t>(config_.cells_per_side) +
         static_cast<std::size_t>(iy & mask_);
}

void TerrainGrid::add_ground_point(const Eigen::Vector3d& p, std::int64_t scan) {
  const std::int32_t ix = floor_index(p.x() / config_.cell_m);
  const std::int32_t iy = floor_index(p.y() / config_.cell_m);
  Cell& c = cells_[slot(ix, iy)];
  const std::int64_t key = key_of(ix, iy);
  if (c.key != key) {  // the ring has moved on: this slot now holds another place
    c = Cell{};
    c.key = key;
    c.first = p.z();
    c.first_scan = scan;
  }
  c.last_scan = scan;
  const double d = p.z() - c.first;
  c.sum_n += p.x() - ix * config_.cell_m;
  c.sum_e += p.y() - iy * config_.cell_m;
  c.sum += d;
  c.sum_sq += d * d;
  ++c.count;
}

template <typename F>
void TerrainGrid::for_each_cell(const Eigen::Vector2d& centre, double r, int stride, F&& f) const {
  const std::int32_t ix0 = floor_index((centre.x() - r) / config_.cell_m);
  const std::int32_t ix1 = floor_index((centre.x() + r) / config_.cell_m);
  const std::int32_t iy0 = floor_index((centre.y() - r) / config_.cell_m);
  const std::int32_t iy1 = floor_index((centre.y() + r) / config_.cell_m);
  for (std::int32_t ix = ix0; ix <= ix1; ix += stride) {
    for (std::int32_t iy = iy0; iy <= iy1; iy += stride) {
      const Cell& c = cells_[slot(ix, iy)];
      if (c.key != key_of(ix, iy) || c.count < config_.min_points_per_cell) continue;
      // Where the cell's points are, not its corner: exact planes on slopes.
      const Eigen::Vector2d pos(ix * config_.cell_m + c.sum_n / c.count - centre.x(),
                                iy * config_.cell_m + c.sum_e / c.count - centre.y());
      if (pos.squaredNorm() > r * r) continue;
      // Weight = points in the cell, capped so that one dense cell does not dominate.
      f(c, pos, c.first + c.sum / c.count, static_cast<double>(std::min(c.count, 16)));
    }
  }
}

TerrainQuery TerrainGrid::ground_below(double n, double e, double line_sigma_m) const {
  TerrainQuery q;
  const Eigen::Vector2d centre(n, e);
  const double r = config_.query_radius_m;
  // Weighted least squares d = a + b dn + c de over the cell means.
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  double wsum = 0.0, var_within = 0.0;
  std::int64_t scan_lo = INT64_MAX, scan_hi = INT64_MIN;
  double nearest_sq = r * r;
  double cell_noise = 0.0;  // expected variance of a cell mean from the lines' errors (weighted sum)
  for_each_cell(centre, r, 1, [&](const Cell& c, const Eigen::Vector2d& pos, double mean, double w) {
    scan_lo = std::min(scan_lo, c.first_scan);
    scan_hi = std::max(scan_hi, c.last_scan);
    nearest_sq = std::min(nearest_sq, pos.squaredNorm());
    const double lines = static_cast<double>(std::min<std::int64_t>(c.last_scan - c.first_scan + 1, 16));
    cell_noise += w * line_sigma_m * line_sigma_m / lines;
    const double m = c.sum / c.count;
    const Eigen::Vector3d a(1.0, pos.x(), pos.y());
    ata += w * a * a.transpose();
    atb += w * mean * a;
    wsum += w;
    var_within += w * std::max(c.sum_sq / c.count - m * m, 0.0);
    ++q.cells;
  });
  if (q.cells < config_.min_cells) return q;
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(ata);
  Eigen::Vector3d x;
  if (ldlt.info() == Eigen::Success && std::abs(ldlt.vectorD().minCoeff()) > 1e-9 * wsum) {
    x = ldlt.solve(atb);
  } else {
    x = Eigen::Vector3d(atb(0) / wsum, 0.0, 0.0);  // degenerate layout: the mean
  }
  // Leverage of the centre, 1 + m' C^-1 m for the cells' weighted centroid m
  // and spread C (each cell spread over its own extent, so that one line of
  // cells stays finite): the variance of the plane there over that of a mean.
  const double cell_extent_var = config_.cell_m * config_.cell_m / 12.0;
  Eigen::Matrix3d ata_spread = ata;
  ata_spread(1, 1) += wsum * cell_extent_var;
  ata_spread(2, 2) += wsum * cell_extent_var;
  q.leverage = std::max(1.0, wsum * ata_spread.ldlt().solve(Eigen::Vector3d::UnitX())(0));
  // Residual spread of the cell means about the plane, and the points' own spread.
  double res = 0.0;
  for_each_cell(centre, r, 1, [&](const Cell&, const Eigen::Vector2d& pos, double mean, double w) {
    const double d = mean - (x(0) + x(1) * pos.x() + x(2) * pos.y());
    res += w * d * d;
  });
  q.ok = true;
  q.ground_d = x(0);
  q.slope_n = x(1);
  q.slope_e = x(2);
  // Residuals beyond the cells' own noise are the ground departing from a
  // plane (a step's edge within the radius, bumps): not averaged down.
  const double noise_var = line_sigma_m > 0.0 ? cell_noise / wsum : var_within / wsum / 16.0;
  const double misfit_var = std::max(0.0, res / wsum - noise_var);
  q.misfit_m = std::sqrt(misfit_var);
  // Lines closer than 0.1 m (a hover, a slow pass) add no independent error.
  q.scans = static_cast<int>(std::min<double>(static_cast<double>(scan_hi - scan_lo + 1), 2.0 * r / 0.1));
  q.gap_m = std::sqrt(nearest_sq);
  return q;
}

void LineProfile::add(const Eigen::Vector2d& seen_ne, const Eigen::Vector2d& placed_ne, double ground_d) {
  recent_[static_cast<std::size_t>(recent_head_)] = Line{seen_ne, placed_ne, ground_d, 1.0};
  recent_head_ = (recent_head_ + 1) % kRecent;
  recent_size_ = std::min(recent_size_ + 1, kRecent);
  ++added_;
  find_jump();
  // Lines placed closer than this to one of the last few add no baseline
  // over the way to below (a hover, whose heading and position jitter).
  constexpr double kMergeDistance_m = 0.25;
  constexpr int kMergeWith = 4;
  constexpr double kMaxMerged = 40.0;  // a second of lines: their errors may correlate beyond
  for (int k = 0; k < std::min(kMergeWith, size_); ++k) {
    Line& l = lines_[static_cast<std::size_t>((head_ - 1 - k + kCapacity) % kCapacity)];
    if ((placed_ne - l.placed_ne).norm() >= kMergeDistance_m) continue;
    // A full line's mean follows new lines slowly (a drifting hover).
    const double w = 1.0 / (std::min(l.lines, kMaxMerged - 1.0) + 1.0);
    l.seen_ne += w * (seen_ne - l.seen_ne);
    l.placed_ne += w * (placed_ne - l.placed_ne);
    l.ground_d += w * (ground_d - l.ground_d);
    l.lines = std::min(l.lines + 1.0, kMaxMerged);
    return;
  }
  lines_[static_cast<std::size_t>(head_)] = Line{seen_ne, placed_ne, ground_d, 1.0};
  head_ = (head_ + 1) % kCapacity;
  size_ = std::min(size_ + 1, kCapacity);
}

double SlopePrior::sigma() const {
  if (level_share <= 0.0 || level_share >= 1.0 || level_sigma <= 0.0) return slope_sigma;
  return std::sqrt(level_share * level_sigma * level_sigma + (1.0 - level_share) * slope_sigma * slope_sigma);
}

TerrainRise LineProfile::rise_between(const Eigen::Vector2d& below, const Eigen::Vector2d& ahead,
                                      double line_sigma_m, const SlopePrior& prior, double radius_m) const {
  TerrainRise rise;
  const bool two_parts = prior.level_share > 0.0 && prior.level_share < 1.0 && prior.level_sigma > 0.0;
  if (prior.slope_sigma <= 0.0 || line_sigma_m <= 0.0) return rise;
  const auto near = [&](const Line& l) { return (l.placed_ne - ahead).squaredNorm() <= radius_m * radius_m; };
  // Weighted by the lines merged into each entry.
  double n = 0.0, w_total = 0.0, z_sum = 0.0, inverse_weights = 0.0;
  Eigen::Vector2d x_sum = Eigen::Vector2d::Zero(), w_sum = Eigen::Vector2d::Zero();
  for (int i = 0; i < size_; ++i) {
    const Line& l = lines_[static_cast<std::size_t>(i)];
    if (!near(l)) continue;
    n += 1.0;
    w_total += l.lines;
    inverse_weights += 1.0 / l.lines;
    x_sum += l.lines * (l.seen_ne - ahead);
    w_sum += l.lines * (l.placed_ne - ahead);
    z_sum += l.lines * l.ground_d;
  }
  if (n < 1.0) return rise;
  const Eigen::Vector2d x_mean = x_sum / w_total, w_mean = w_sum / w_total;
  const double z_mean = z_sum / w_total;
  // Moments about the means: instrument w with the places x, with itself, and with the depths.
  Eigen::Matrix2d s_wx = Eigen::Matrix2d::Zero(), s_ww = Eigen::Matrix2d::Zero();
  Eigen::Vector2d s_wz = Eigen::Vector2d::Zero();
  for (int i = 0; i < size_; ++i) {
    const Line& l = lines_[static_cast<std::size_t>(i)];
    if (!near(l)) continue;
    const Eigen::Vector2d dx = l.seen_ne - ahead - x_mean, dw = l.placed_ne - ahead - w_mean;
    const double dz = l.ground_d - z_mean;
    s_wx += l.lines * dw * dx.transpose();
    s_ww += l.lines * dw * dw.transpose();
    s_wz += l.lines * dw * dz;
  }
  // Instrumental-variable fit with the prior: the lines' information on the
  // slope g is s_xw s_ww^-1 s_wx / s^2 (a plain fit's spread / s^2 where the
  // instrument is the place itself); s_ww holds at least the spread of one
  // place (a line), so that a straight track stays finite across it.
  const double line_var = line_sigma_m * line_sigma_m;
  constexpr double kPlaceSpread_m2 = 0.01;  // (0.1 m)^2 per line
  const Eigen::Matrix2d s_ww_inv = (s_ww + w_total * kPlaceSpread_m2 * Eigen::Matrix2d::Identity()).inverse();
  const Eigen::Matrix2d a = s_wx.transpose() * s_ww_inv;  // s_xw s_ww^-1
  const Eigen::Matrix2d data_information = a * s_wx / line_var;
  const Eigen::Vector2d data_vector = a * s_wz / line_var;
  // Each part of the prior: its posterior (mean, covariance) and how likely
  // the lines are under it, log p(lines | part) up to a common constant:
  // log |prior information|^1/2 - log |posterior information|^1/2 + b' mean / 2.
  struct Part {
    Eigen::Vector2d mean;
    Eigen::Matrix2d cov;
    double log_weight;
  };
  const auto part = [&](double share, double sigma) {
    const Eigen::Matrix2d information = data_information + Eigen::Matrix2d::Identity() / (sigma * sigma);
    const Eigen::LDLT<Eigen::Matrix2d> ldlt(information);
    Part p;
    p.mean = ldlt.solve(data_vector);
    p.cov = ldlt.solve(Eigen::Matrix2d::Identity());
    p.log_weight = std::log(share) - 2.0 * std::log(sigma) - 0.5 * std::log(information.determinant()) +
                   0.5 * data_vector.dot(p.mean);
    return p;
  };
  const Part sloped = part(two_parts ? 1.0 - prior.level_share : 1.0, prior.slope_sigma);
  Eigen::Vector2d slope = sloped.mean;
  Eigen::Matrix2d slope_cov = sloped.cov;
  if (two_parts) {
    const Part level = part(prior.level_share, prior.level_sigma);
    const double w_level = 1.0 / (1.0 + std::exp(std::clamp(sloped.log_weight - level.log_weight, -50.0, 50.0)));
    slope = w_level * level.mean + (1.0 - w_level) * sloped.mean;
    // The mixture's covariance: each part's, and the spread of their means.
    slope_cov = w_level * (level.cov + level.mean * level.mean.transpose()) +
                (1.0 - w_level) * (sloped.cov + sloped.mean * sloped.mean.transpose()) - slope * slope.transpose();
  }
  // The lines' scatter about the plane beyond their own noise: the ground
  // departs from a plane, and below may too.
  double residual = 0.0;
  for (int i = 0; i < size_; ++i) {
    const Line& l = lines_[static_cast<std::size_t>(i)];
    if (!near(l)) continue;
    const double r = l.ground_d - z_mean - slope.dot(l.seen_ne - ahead - x_mean);
    residual += r * r;
  }
  const double misfit_var = n > 6.0 ? std::max(0.0, (residual - line_var * inverse_weights) / (n - 3.0)) : 0.0;
  const Eigen::Vector2d way = below - ahead;
  rise.delta_d = slope.dot(way);
  rise.sigma_m = std::sqrt(std::max(0.0, way.dot(slope_cov * way)) + misfit_var);
  rise.scans = static_cast<int>(w_total);
  rise.ok = std::isfinite(rise.sigma_m) && std::isfinite(rise.delta_d);
  return rise;
}

namespace {
constexpr int kShadowSide = 3;  // lines on either side of a jump, averaged and checked steady
}  // namespace

const LineProfile::Line& LineProfile::recent_back(int k) const {
  return recent_[static_cast<std::size_t>((recent_head_ - 1 - k + 2 * kRecent) % kRecent)];
}

void LineProfile::find_jump() {
  constexpr double kJump_m = 0.5;      // the ground seen moves this much further than the lines' places
  constexpr double kSteady_m = 0.3;    // while on either side it moves on with them
  constexpr double kMinDrop_m = 0.15;  // and the far side lies this much lower
  // The far side: the newest kShadowSide lines, steady. The jump before them
  // takes one line step, or two where a line straddles the rim.
  const auto step = [&](int k) {  // how much further line k - 1 back is seen than placed, from line k back
    const Line& a = recent_back(k);
    const Line& b = recent_back(k - 1);
    return (b.seen_ne - a.seen_ne).norm() - (b.placed_ne - a.placed_ne).norm();
  };
  const auto steady = [&](int newest, int count) {  // lines newest..newest+count-1 back
    for (int k = newest + 1; k < newest + count; ++k)
      if (std::abs(step(k)) > kSteady_m) return false;
    return true;
  };
  const auto mean_d = [&](int newest) {
    double d = 0.0;
    for (int k = newest; k < newest + kShadowSide; ++k) d += recent_back(k).ground_d / kShadowSide;
    return d;
  };
  if (recent_size_ < 2 * kShadowSide + 1 || !steady(0, kShadowSide)) return;
  const int far_line = kShadowSide - 1;  // the oldest of the far side's lines
  for (int straddling = 0; straddling <= 1; ++straddling) {
    const int rim = far_line + 1 + straddling;
    if (rim + kShadowSide > recent_size_) return;
    double jump = 0.0;
    for (int k = far_line + 1; k <= rim; ++k) jump += step(k);
    if (jump < kJump_m || !steady(rim, kShadowSide)) continue;
    const double far = mean_d(0), drop = far - mean_d(rim);
    if (drop < kMinDrop_m) return;  // a step up, or a stray line
    // The rim itself lies between the last ground seen before it and where
    // the next line would have met that ground: half way, to within half a
    // line's step either way.
    const Eigen::Vector2d rim_ne =
        recent_back(rim).seen_ne + 0.5 * (recent_back(rim - 1).placed_ne - recent_back(rim).placed_ne);
    jumps_[static_cast<std::size_t>(jump_head_)] =
        Jump{rim_ne, recent_back(far_line).seen_ne, far, drop, added_ - kShadowSide};
    jump_head_ = (jump_head_ + 1) % kJumps;
    jump_count_ = std::min(jump_count_ + 1, kJumps);
    return;
  }
}

LineProfile::Shadow LineProfile::shadow_below(const Eigen::Vector2d& below) const {
  constexpr double kAside_m = 2.0;  // below lies this close to the jump's track
  Shadow shadow;
  for (int k = 0; k < jump_count_; ++k) {  // the newest shadow first
    const Jump& j = jumps_[static_cast<std::size_t>((jump_head_ - 1 - k + kJumps) % kJumps)];
    if (added_ - j.line >= kCapacity) break;  // older than 20 s: the ground may have been seen since
    const Eigen::Vector2d jump = j.beyond_ne - j.rim_ne;
    const double length = jump.norm();
    const Eigen::Vector2d u = jump / length, to_below = below - j.rim_ne;
    const double along = to_below.dot(u);
    if (along < 0.0 || along > length || (to_below - along * u).norm() > kAside_m) continue;
    shadow.found = true;
    shadow.far_ground_d = j.beyond_ground_d;
    shadow.drop_m = j.drop_m;
    shadow.lines = kShadowSide;
    return shadow;
  }
  return shadow;
}

}  // namespace slant
