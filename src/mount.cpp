#include "slant/mount.hpp"

#include <cmath>

namespace slant {

namespace {
double effective_range(double max_range_m, double channel_width_m) {
  const double half = 0.5 * channel_width_m;
  const double r2 = max_range_m * max_range_m - half * half;
  return r2 > 0.0 ? std::sqrt(r2) : 0.0;
}
}  // namespace

std::optional<double> kappa_for_max_height(double max_height_m, double max_range_m,
                                           double channel_width_m) {
  const double reach = effective_range(max_range_m, channel_width_m);
  if (max_height_m <= 0.0 || reach <= 0.0 || max_height_m > reach) return std::nullopt;
  return std::asin(max_height_m / reach);
}

double max_height_for_kappa(double kappa_rad, double max_range_m, double channel_width_m) {
  return effective_range(max_range_m, channel_width_m) * std::sin(kappa_rad);
}

double ground_line_distance(double kappa_rad, double height_m) {
  return height_m / std::tan(kappa_rad);
}

}  // namespace slant
