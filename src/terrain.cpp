#include "slant/terrain.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace slant {

namespace {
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
  const auto ix = static_cast<std::int32_t>(std::floor(p.x() / config_.cell_m));
  const auto iy = static_cast<std::int32_t>(std::floor(p.y() / config_.cell_m));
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
  const auto ix0 = static_cast<std::int32_t>(std::floor((centre.x() - r) / config_.cell_m));
  const auto ix1 = static_cast<std::int32_t>(std::floor((centre.x() + r) / config_.cell_m));
  const auto iy0 = static_cast<std::int32_t>(std::floor((centre.y() - r) / config_.cell_m));
  const auto iy1 = static_cast<std::int32_t>(std::floor((centre.y() + r) / config_.cell_m));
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
  // Residual spread of the cell means about the plane, and the points' own spread.
  double res = 0.0;
  for_each_cell(centre, r, 1, [&](const Cell&, const Eigen::Vector2d& pos, double mean, double w) {
    const double d = mean - (x(0) + x(1) * pos.x() + x(2) * pos.y());
    res += w * d * d;
  });
  const double cell_var = res / wsum + var_within / wsum / 16.0;
  q.ok = true;
  q.ground_d = x(0);
  q.slope_n = x(1);
  q.slope_e = x(2);
  // Residuals beyond the cells' own noise are the ground departing from a
  // plane (a step's edge within the radius, bumps): not averaged down.
  const double noise_var = line_sigma_m > 0.0 ? cell_noise / wsum : var_within / wsum / 16.0;
  const double misfit_var = std::max(0.0, res / wsum - noise_var);
  q.sigma_m = std::sqrt(cell_var / std::max(1.0, q.cells / 3.0) + misfit_var);
  q.misfit_m = std::sqrt(misfit_var);
  // Lines closer than 0.1 m (a hover, a slow pass) add no independent error.
  q.scans = static_cast<int>(std::min<double>(static_cast<double>(scan_hi - scan_lo + 1), 2.0 * r / 0.1));
  q.gap_m = std::sqrt(nearest_sq);
  return q;
}

TerrainRise TerrainGrid::rise_between(const Eigen::Vector2d& below, const Eigen::Vector2d& ahead,
                                      double line_sigma_m) const {
  // A plane over a 20 m radius is fixed as well by every fourth cell each way,
  // at a sixteenth of the cost (it runs every scan in a hover).
  constexpr int kRiseStride = 4;
  // Scan lines closer than this along the way add no independent slope.
  constexpr double kLineSpacing_m = 0.1;
  // Below this baseline along the way the slope is not estimated (the prior holds).
  constexpr double kMinBaseline_m = 1.0;
  TerrainRise rise;
  const double r = std::min(config_.rise_radius_m, 0.45 * config_.cell_m * config_.cells_per_side);
  const Eigen::Vector2d way = below - ahead;
  const double dist = way.norm();
  if (dist < 1e-6) {
    rise.ok = true;
    return rise;
  }
  const Eigen::Vector2d u = way / dist;
  // Two passes over the cells: the plane d = a + b dn + c de, then its
  // residuals and the spread of the cells along the way.
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  double wsum = 0.0, s_sum = 0.0;
  int cells = 0;
  std::int64_t scan_lo = INT64_MAX, scan_hi = INT64_MIN;
  for_each_cell(ahead, r, kRiseStride, [&](const Cell& c, const Eigen::Vector2d& pos, double mean, double w) {
    const Eigen::Vector3d a(1.0, pos.x(), pos.y());
    ata += w * a * a.transpose();
    atb += w * mean * a;
    wsum += w;
    s_sum += w * pos.dot(u);
    ++cells;
    scan_lo = std::min(scan_lo, c.first_scan);
    scan_hi = std::max(scan_hi, c.last_scan);
  });
  if (cells < config_.min_cells) return rise;
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(ata);
  if (ldlt.info() != Eigen::Success || std::abs(ldlt.vectorD().minCoeff()) <= 1e-9 * wsum) return rise;
  const Eigen::Vector3d x = ldlt.solve(atb);
  const double s_mean = s_sum / wsum;
  double res = 0.0, var_s = 0.0, cell_noise = 0.0;
  for_each_cell(ahead, r, kRiseStride, [&](const Cell& c, const Eigen::Vector2d& pos, double mean, double w) {
    const double d = mean - (x(0) + x(1) * pos.x() + x(2) * pos.y());
    res += w * d * d;
    const double lines = static_cast<double>(std::min<std::int64_t>(c.last_scan - c.first_scan + 1, 16));
    cell_noise += w * line_sigma_m * line_sigma_m / lines;
    const double s = pos.dot(u) - s_mean;
    var_s += w * s * s;
  });
  var_s /= wsum;
  // The scans behind the slope along the way count only as far as they lie at
  // different places along it: a hover scans one line many times, and the
  // spread of its cells is the cells' size, not a baseline.
  const double extent_m = std::sqrt(12.0 * var_s);  // of a uniform spread
  rise.scans = static_cast<int>(std::min<double>(static_cast<double>(scan_hi - scan_lo + 1),
                                                 std::max(1.0, extent_m / kLineSpacing_m)));
  if (var_s <= 0.0 || extent_m < kMinBaseline_m) return rise;
  // Slope along the way from N lines spread var_s: var(slope) = s^2 / (N var_s);
  // and the ground below departs from the plane as much as the cells do
  // beyond their own noise.
  const double slope_var = line_sigma_m * line_sigma_m / (rise.scans * var_s);
  rise.delta_d = x(1) * way.x() + x(2) * way.y();
  const double misfit_var = std::max(0.0, (res - cell_noise) / wsum);  // beyond the cells' own noise
  rise.sigma_m = std::sqrt(dist * dist * slope_var + misfit_var);
  rise.ok = std::isfinite(rise.sigma_m);
  return rise;
}

}  // namespace slant
