// slant-mount: the mounting geometry of the tilted scanner (cli.md).
#include <cmath>
#include <cstdio>
#include <optional>

#include <CLI/CLI.hpp>

#include "slant/cli_parse.hpp"
#include "slant/geometry.hpp"
#include "slant/mount.hpp"

int main(int argc, char** argv) {
  CLI::App app{"slant-mount: choose the downward tilt kappa of the scanner, or check one.\n"
               "  --max-height H --max-range R   prints kappa [deg]\n"
               "  --kappa K --max-range R        prints the highest height at which the ground is seen\n"
               "                                 and where the scan line meets the ground"};
  std::optional<double> max_height, kappa_deg;
  double max_range = 30.0;
  double channel_width = 0.0;
  auto* h = app.add_option("--max-height", max_height, "highest operating height above ground [m]")->check(CLI::PositiveNumber);
  auto* k = app.add_option("--kappa", kappa_deg, "downward tilt of the centre ray [deg]")->check(CLI::Range(0.01, 89.99));
  app.add_option("--max-range", max_range, "range of the sensor [m] (UTM-30LX: 30)")->check(CLI::PositiveNumber);
  app.add_option("--channel-width", channel_width, "width of the ground channel that must be seen [m]")->check(CLI::NonNegativeNumber);
  h->excludes(k);
  k->excludes(h);
  if (const auto rc = slant::parse_command_line(app, argc, argv)) return *rc;
  if (!max_height && !kappa_deg) {
    std::fprintf(stderr, "slant-mount: give --max-height or --kappa (see --help)\n");
    return 2;
  }
  if (2.0 * max_range <= channel_width) {
    std::fprintf(stderr, "slant-mount: --channel-width %.2f m does not fit in a %.2f m range\n", channel_width, max_range);
    return 2;
  }
  if (max_height) {
    const auto kappa = slant::kappa_for_max_height(*max_height, max_range, channel_width);
    if (!kappa) {
      std::fprintf(stderr, "slant-mount: the ground cannot be seen from %.2f m with %.2f m range\n", *max_height, max_range);
      return 1;
    }
    std::printf("kappa_deg = %.2f\n", *kappa * slant::kRadToDeg);
    std::printf("# centre ray meets the ground %.1f m ahead at %.2f m height\n",
                slant::ground_line_distance(*kappa, *max_height), *max_height);
    return 0;
  }
  const double kappa = *kappa_deg * slant::kDegToRad;
  const double top = slant::max_height_for_kappa(kappa, max_range, channel_width);
  std::printf("max_height_m = %.2f\n", top);
  std::printf("# height [m]   scan line ahead [m]\n");
  for (double height : {1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0}) {
    if (height > top + 1e-9) break;
    std::printf("  %5.1f        %6.1f\n", height, slant::ground_line_distance(kappa, height));
  }
  return 0;
}
