#pragma once
// Beyond the paper: a bounded 2.5-D model of the ground already scanned.
// The tilted scanner sees the ground ~h/tan(kappa) ahead; seconds later the
// aircraft is above that ground. Ground points go into an elevation grid that
// moves with the aircraft (a ring buffer of cells), and the height is read
// from the ground directly below — right over slopes and steps, where the
// per-scan estimate is biased by the ground ahead.
#include <array>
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
  // Where the ground below has not been seen yet, the per-scan height (of the
  // ground ahead) is corrected by the rise of the ground between there and
  // below, from the scan lines seen within this radius (LineProfile).
  double rise_radius_m = 20.0;
};

// What the ground's slope is before any line tells it: most fields are nearly
// level, some slope. A mixture of two zero-mean Gaussians on each component of
// the slope (tangents): level ground (share level_share, spread level_sigma)
// and sloped ground (spread slope_sigma). Lines over level ground then shrink
// toward level far more than a single wide prior lets them, while a real slope
// soon outweighs the level part. level_share 0: one Gaussian of slope_sigma.
struct SlopePrior {
  double level_share = 0.0;
  double level_sigma = 0.0;
  double slope_sigma = 0.0;
  double sigma() const;  // of the mixture, each way: what it says with no lines
};

// How much the ground below lies lower (d larger) than the ground ahead.
struct TerrainRise {
  bool ok = false;
  double delta_d = 0.0;  // ground_d(below) - ground_d(ahead) [m]
  double sigma_m = 0.0;
  int scans = 0;         // scans behind the estimate
};

struct TerrainQuery {
  bool ok = false;
  double ground_d = 0.0;  // ground's down coordinate below the query point [m]
  double misfit_m = 0.0;  // how far the cells depart from the plane beyond their own noise
  double slope_n = 0.0;   // d(ground_d)/dn of the local plane (down per metre north)
  double slope_e = 0.0;   // d(ground_d)/de
  int cells = 0;          // cells used
  int scans = 0;          // scan lines behind it (as far as they lie apart)
  double gap_m = 0.0;     // from the query point to the nearest cell with data (a shadow behind a step)
  // How much the plane's value at the query point is more uncertain than the
  // mean of its cells: 1 with the cells all round it, more where they lie to
  // one side (the plane is extrapolated: the first metres over new ground).
  double leverage = 1.0;
};

class TerrainGrid {
 public:
  explicit TerrainGrid(const TerrainConfig& config = {});  // allocates once

  // scan: index of the scan the point belongs to (its errors are common to the scan).
  void add_ground_point(const Eigen::Vector3d& p_ned, std::int64_t scan);
  // Ground below (n, e): a weighted plane through the cells within the radius,
  // evaluated at the centre (unbiased on a slope even with one-sided data).
  // Not ok where the ground below has not been seen (yet).
  // line_sigma_m: the error common to one scan's points (as for rise_between);
  // a cell's mean is that noisy over the lines it holds, and residuals beyond
  // it are the ground departing from the plane. 0: from the points' spread.
  TerrainQuery ground_below(double n, double e, double line_sigma_m = 0.0) const;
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
    std::int64_t first_scan = 0;
    std::int64_t last_scan = 0;
  };
  std::size_t slot(std::int32_t ix, std::int32_t iy) const;
  // Calls f(cell, position relative to centre, mean d, weight) for every cell
  // with data within radius of centre.
  template <typename F>
  void for_each_cell(const Eigen::Vector2d& centre, double radius, int stride, F&& f) const;

  TerrainConfig config_;
  std::int32_t mask_;
  std::vector<Cell> cells_;
};

// Where each recent scan line met the ground ahead: one point per line (its
// median ray), because a line's points share its attitude error and only
// lines at different places tell a slope. Before the aircraft is over ground
// it has seen, the rise from the ground ahead to the ground below comes from
// these lines' slope, a Bayesian fit with a prior on the slope: a single line
// or a hover fits any slope, and the prior holds there.
// A line's attitude error moves it along its rays (deeper and nearer at once),
// which a plain fit of depth over place would take for a slope (in a hover,
// the slope of the rays themselves). So each line also carries a place free
// of that error (the navigation's position and heading, a smoothed distance
// ahead), and the fit uses it as an instrument for the line's place.
// Lines placed where one of the last few was (a hover) merge into it, up to
// a second's worth, so that a long hover keeps the approach's lines.
// Fixed size, no heap.
class LineProfile {
 public:
  static constexpr int kCapacity = 800;  // 20 s at 40 Hz

  // seen_ne: where the line's points are; placed_ne: the error-free place.
  void add(const Eigen::Vector2d& seen_ne, const Eigen::Vector2d& placed_ne, double ground_d);
  // Rise from ahead to below, from the lines placed within radius_m of ahead,
  // each with the white error line_sigma_m, the slope a priori as `prior`
  // says. Its sigma_m holds the slope's posterior uncertainty over the way
  // (the mixture's, both parts weighed by how well they explain the lines) and
  // the ground's departure from a plane.
  TerrainRise rise_between(const Eigen::Vector2d& below_ne, const Eigen::Vector2d& ahead_ne, double line_sigma_m,
                           const SlopePrior& prior, double radius_m) const;
  // A shadow below: two successive lines whose ground jumps far ahead while
  // their places move on by little (the ground beyond a step down or a
  // ditch's near rim hides from the tilted rays), and below lies between
  // them. The ground there is hidden; the nearest seen ground lower than the
  // rim is the far side's, the mean of the first lines beyond the jump.
  struct Shadow {
    bool found = false;
    double far_ground_d = 0.0;
    double drop_m = 0.0;  // below the rim's ground, as seen
    int lines = 0;        // averaged for far_ground_d, and for the rim's ground
  };
  Shadow shadow_below(const Eigen::Vector2d& below_ne) const;
  void clear() { head_ = size_ = jump_head_ = jump_count_ = recent_head_ = recent_size_ = 0; added_ = 0; }

 private:
  struct Line {
    Eigen::Vector2d seen_ne, placed_ne;  // means over the lines merged
    double ground_d;
    double lines;  // merged into it (its error variance is the line's over this)
  };
  struct Jump {  // a shadow found between two lines: from the rim to the ground beyond
    Eigen::Vector2d rim_ne, beyond_ne;
    double beyond_ground_d;
    double drop_m;      // how much lower the ground beyond lies than the rim
    std::int64_t line;  // the line beyond, counted from the first (added_)
  };
  static constexpr int kJumps = 16;
  // The last lines as they came (not merged), where jumps are looked for.
  static constexpr int kRecent = 10;
  const Line& recent_back(int k) const;  // k lines before the newest
  void find_jump();
  std::array<Line, kRecent> recent_{};
  int recent_head_ = 0, recent_size_ = 0;

  std::array<Line, kCapacity> lines_{};
  int head_ = 0, size_ = 0;
  std::int64_t added_ = 0;  // lines ever added
  std::array<Jump, kJumps> jumps_{};
  int jump_head_ = 0, jump_count_ = 0;
};

}  // namespace slant
