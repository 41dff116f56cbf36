// slant-calibrate: the mount (kappa, scan-plane roll, lever arm z) from a
// recording over flat ground, printed as a TOML [mount] table (cli.md).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include "slant/calibrate/mount_estimator.hpp"
#include "slant/calibrate/recording_rays.hpp"
#include "slant/calibrate/report.hpp"
#include "slant/calibrate/time_offset.hpp"
#include "slant/cli_parse.hpp"
#include "slant/config_file.hpp"
#include "slant/slog/reader.hpp"

namespace {

constexpr int kMaxProblemLines = 20;

slant::calibrate::GroundModel ground_model(const std::string& name) {
  using slant::calibrate::GroundModel;
  if (name == "level") return GroundModel::kLevel;
  if (name == "sloped") return GroundModel::kSloped;
  return GroundModel::kAuto;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace slant::calibrate;
  CLI::App app{
      "slant-calibrate: estimates the scanner's mount (kappa, the scan plane's roll about the\n"
      "centre ray, and the lever arm's vertical offset where the flight shows it) from a\n"
      "recording over flat ground, with the navigation's altitude and attitude as the reference.\n"
      "Prints a TOML [mount] table; what the flight does not determine is left out, saying why."};
  std::string log_path, config_path;
  std::string ground = "auto";
  bool no_lever = false;
  CollectOptions collect;
  EstimatorOptions opt;
  double max_angle_deg = 60.0, max_sigma_deg = 0.25;
  bool no_time_offset = false;
  OffsetOptions offset_opt;
  app.add_option("log", log_path, "recording (.slog) over flat ground")->required();
  app.add_option("--config", config_path,
                 "configuration file (TOML); its [mount] is the configured mount, "
                 "else the recording's");
  app.add_option("--ground", ground,
                 "ground model: level, sloped, or auto (sloped where the flight tells the "
                 "slopes from the mount angles)")
      ->check(CLI::IsMember({"level", "sloped", "auto"}))
      ->capture_default_str();
  app.add_flag("--no-lever", no_lever, "do not estimate the lever arm's z");
  app.add_option("--step-stride", collect.step_stride, "use every n-th step")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--max-angle", max_angle_deg,
                 "use steps within this scan angle of the front [deg]")
      ->check(CLI::Range(1.0, 135.0))
      ->capture_default_str();
  app.add_option("--block-scans", opt.scans_per_block,
                 "consecutive scans whose errors count as correlated (one block)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--max-sigma-deg", max_sigma_deg,
                 "an angle less certain than this is not observable [deg]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-sigma-m", opt.max_lever_sigma_m,
                 "a lever arm z less certain than this is not observable [m]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--no-time-offset", no_time_offset,
               "do not estimate the navigation's time offset ([pipeline] nav_time_offset_ms)");
  app.add_option("--max-sigma-ms", offset_opt.max_sigma_ms,
                 "a time offset less certain than this is not observable [ms]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  if (const auto rc = slant::parse_command_line(app, argc, argv)) return *rc;
  collect.max_scan_angle_rad = max_angle_deg * slant::kDegToRad;
  opt.max_angle_sigma_rad = max_sigma_deg * slant::kDegToRad;
  opt.estimate_lever_z = !no_lever;
  opt.ground = ground_model(ground);

  slant::slog::Reader reader;
  const slant::slog::OpenStatus opened = reader.open(log_path);
  if (!opened.ok) {
    std::fprintf(stderr, "slant-calibrate: %s\n", opened.message.c_str());
    return 1;
  }
  // The configured mount: the recording's meta unless the file sets [mount]
  // (the rule of slant-replay).
  slant::Config config;
  std::string mount_source = "the recording's meta [mount]";
  try {
    if (slant::load_config_for_recording(reader.meta(), log_path, config_path, config))
      mount_source = config_path;
    else if (!config_path.empty())
      mount_source = "the recording's meta [mount] (" + config_path + " sets none)";
  } catch (const slant::ConfigError& e) {
    std::fprintf(stderr, "slant-calibrate: %s\n", e.what());
    return 1;
  }

  int problems = 0;
  const auto on_problem = [&](const std::string& line) {
    if (++problems <= kMaxProblemLines)
      std::fprintf(stderr, "slant-calibrate: %s: %s\n", log_path.c_str(), line.c_str());
  };
  // The rays with the configured time offset applied, as the pipeline applies it.
  const auto offset_ns = [](double ms) { return static_cast<std::int64_t>(std::llround(ms * 1e6)); };
  collect.attitude_offset_ns = offset_ns(config.pipeline.nav_time_offset_ms);
  const RayCollection rays = collect_ground_rays(reader, config, collect, on_problem);
  if (problems > kMaxProblemLines)
    std::fprintf(stderr, "slant-calibrate: %s: %d more problems not shown\n", log_path.c_str(),
                 problems - kMaxProblemLines);

  EstimateResult est = estimate_mount(rays.rays, config.pipeline.mount, opt);
  std::vector<GroundRay> mirror_rays = rays.mirror_rays;
  OffsetResult offset;
  if (est.ok && !no_time_offset) {
    // Every candidate offset reads the recording again (the problems were reported once).
    const auto collection_at = [&](double ms) {
      CollectOptions c = collect;
      c.attitude_offset_ns = offset_ns(ms);
      return collect_ground_rays(reader, config, c);
    };
    const auto rays_at = [&](double ms) { return collection_at(ms).rays; };
    // The ground as the fit at the configured offset found it: the search
    // compares offsets, and a slope that comes and goes with a mount roll
    // (one straight line) would move the score by more than the offset does.
    EstimatorOptions search = opt;
    const bool sloped = est[Param::kSlopeN].state == ParamState::kEstimated ||
                        est[Param::kSlopeE].state == ParamState::kEstimated;
    search.ground = sloped ? GroundModel::kSloped : GroundModel::kLevel;
    offset = estimate_time_offset(rays_at, config.pipeline.mount, search, offset_opt);
    if (!offset.ok) {
      std::fprintf(stderr, "slant-calibrate: %s: time offset not estimated: %s\n",
                   log_path.c_str(), offset.message.c_str());
    } else if (offset.observable) {
      // The mount as it is with the estimated offset applied.
      RayCollection at_offset = collection_at(offset.value_ms);
      const EstimateResult at = estimate_mount(at_offset.rays, config.pipeline.mount, opt);
      if (at.ok) {
        est = at;
        mirror_rays = std::move(at_offset.mirror_rays);
      }
    }
  }
  MirrorEstimate mirror;
  if (est.ok && config.pipeline.mount.mirror.present()) mirror = estimate_mirror(mirror_rays, est, opt);
  if (!est.ok) {
    std::fprintf(stderr, "slant-calibrate: %s: nothing to calibrate from: %s\n", log_path.c_str(),
                 est.message.c_str());
    return 1;
  }
  ReportInput in;
  in.log_name = log_path;
  in.mount_source = mount_source;
  in.estimate = &est;
  in.counters = &rays.counters;
  in.configured = &config;
  in.options = &opt;
  if (!no_time_offset && offset.ok) in.offset = &offset;
  if (config.pipeline.mount.mirror.present()) in.mirror = &mirror;
  const std::string text = format_report(in);
  std::fwrite(text.data(), 1, text.size(), stdout);
  return std::fflush(stdout) == 0 ? 0 : 1;
}
