#pragma once
// Mount planning (design.md, "Choosing kappa"): the centre ray must still reach
// the ground from the highest operating height h_max within the range R, with
// margin for a ground channel of width w: sin(kappa) = h_max / sqrt(R^2 - (w/2)^2).
#include <optional>

namespace slant {

// Kappa [rad] for a highest operating height; nullopt when no tilt reaches.
std::optional<double> kappa_for_max_height(double max_height_m, double max_range_m,
                                           double channel_width_m = 0.0);

// Highest height [m] at which the ground channel is still seen.
double max_height_for_kappa(double kappa_rad, double max_range_m, double channel_width_m = 0.0);

// Distance ahead [m] at which the centre ray meets flat ground from height h.
double ground_line_distance(double kappa_rad, double height_m);

}  // namespace slant
