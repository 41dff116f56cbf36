#pragma once
// Beyond the paper: a bounded 2.5-D model of the ground already scanned.
// The tilted scanner sees the ground ~h/tan(kappa) ahead; seconds later the
// aircraft is above that ground. Ground points go into an elevation grid that
// moves with the aircraft (a ring buffer of cells), and the height is read
// from the ground directly below — right over slopes and steps, where the
// per-scan estimate is biased by the ground ahead.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace slant {

struct TerrainConfig {
  double cell_m = 0.5;          // grid cell
  int cells_per_side = 128;     // power of two; 128 x 0.5 m = a 64 m square around the aircraft
  double query_radius_m = 1.5;  // cells used for the ground below
  int min_cells = 6;            // cells with data needed within the radius
  int min_points_per_cell = 2;
};

struct TerrainQuery {
  bool ok = false;
  double ground_d = 0.0;  // ground's down coordinate below the query point [m]
  double sigma_m = 0.0;   // its standard uncertainty
  double slope_n = 0.0;   // d(ground_d)/dn of the local plane (down per metre north)
  double slope_e = 0.0;   // d(ground_d)/de
  int cells = 0;          // cells used
};

class TerrainGrid {
 public:
  explicit TerrainGrid(const TerrainConfig& config = {});  // allocates once

  void add_ground_point(const Eigen::Vector3d& p_ned);
  // Ground below (n, e): a weighted plane through the cells within the radius,
  // evaluated at the centre (unbiased on a slope even with one-sided data).
  // Not ok where the ground below has not been seen (yet).
  TerrainQuery ground_below(double n, double e) const;
  void clear();

 private:
  struct Cell {
    std::int64_t key = INT64_MIN;  // which (ix, iy) the slot holds now
    double sum = 0.0;              // of d relative to the first point
    double sum_sq = 0.0;
    double first = 0.0;
    double sum_n = 0.0;  // point positions within the cell, for the plane fit
    double sum_e = 0.0;
    std::int32_t count = 0;
  };
  std::size_t slot(std::int32_t ix, std::int32_t iy) const;

  TerrainConfig config_;
  std::int32_t mask_;
  std::vector<Cell> cells_;
};

}  // namespace slant
