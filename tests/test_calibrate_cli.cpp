// slant-calibrate end to end: slant-sim records a calib-* scenario (its meta
// holds the true mount), slant-calibrate runs on it as a user would, with a
// wrong mount configured, and its printed TOML is read back.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "slant/config_file.hpp"
#include "slant/slog/reader.hpp"
#include "slant/slog/writer.hpp"
#include "run_program.hpp"

namespace {

const std::string kSim = std::string(SLANT_BINARY_DIR) + "/bin/slant-sim";
const std::string kCalibrate = std::string(SLANT_BINARY_DIR) + "/bin/slant-calibrate";
const std::string kReplay = std::string(SLANT_BINARY_DIR) + "/bin/slant-replay";
const std::string kSource = std::string(SLANT_SOURCE_DIR) + "/";
const std::string kOut = std::string(SLANT_BINARY_DIR) + "/tests/test_calibrate_cli_";

using Run = slant::test::ProgramRun;
using slant::test::read_text;
using slant::test::write_text;

Run run(const std::string& program, const std::string& args, const std::string& tag) {
  return slant::test::run_program(program, args, kOut + tag);
}

// Records a scenario of scenarios/ (or any path from the source dir); returns the .slog path.
std::string record(const std::string& scenario, const std::string& tag) {
  const std::string slog = kOut + tag + ".slog";
  const Run r = run(kSim, "'" + kSource + scenario + "' --out '" + slog + "'", tag + "_sim");
  INFO(r.err);
  REQUIRE(r.code == 0);
  return slog;
}

std::string wrong_config(const std::string& tag, double kappa_deg, double roll_deg) {
  const std::string path = kOut + tag + "_config.toml";
  std::ostringstream s;
  s << "[mount]\nkappa_deg = " << kappa_deg << "\nroll_deg = " << roll_deg << "\n";
  write_text(path, s.str());
  return path;
}

// One printed estimate: `key = value  # ±sigma, configured c...`.
struct Estimate {
  double value = 0.0, sigma = 0.0, configured = 0.0;
};
std::optional<Estimate> estimate(const std::string& text, const std::string& key) {
  const std::regex line("(^|\n)" + key + " = ([-0-9.]+)  # ±([0-9.]+), configured ([-0-9.]+)");
  std::smatch m;
  if (!std::regex_search(text, m, line)) return std::nullopt;
  return Estimate{std::stod(m[2]), std::stod(m[3]), std::stod(m[4])};
}

int count_lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

// The printed table is valid configuration: it loads, and means what it says.
void check_loads(const std::string& text, double kappa_deg, std::optional<double> roll_deg) {
  slant::Config c;
  REQUIRE_NOTHROW(slant::apply_config(text, "slant-calibrate output", c));
  CHECK(c.pipeline.mount.kappa_rad * slant::kRadToDeg == Approx(kappa_deg).margin(1e-9));
  if (roll_deg)
    CHECK(c.pipeline.mount.roll_rad * slant::kRadToDeg == Approx(*roll_deg).margin(1e-9));
}

// slant-calibrate on a recording with `args`, and with a [mount] of kappa 10.5 / roll 1.0.
Run calibrate(const std::string& slog, const std::string& args, const std::string& tag) {
  return run(kCalibrate, "'" + slog + "' " + args, tag);
}
// The mount alone: the time offset's search reads the flight 13 more times
// and has cases of its own.
Run calibrate_mount(const std::string& slog, const std::string& args, const std::string& tag) {
  return calibrate(slog, "--no-time-offset " + args, tag);
}
std::string wrong(const std::string& tag) {
  return "--config '" + wrong_config(tag, 10.5, 1.0) + "'";
}

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// Columns of a CSV file by name (header first).
std::vector<std::vector<std::string>> csv_columns(const std::string& path,
                                                  const std::vector<std::string>& names) {
  std::istringstream in(read_text(path));
  std::string line;
  std::getline(in, line);
  const auto split = [](const std::string& l) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream s(l);
    while (std::getline(s, cell, ',')) cells.push_back(cell);
    if (!l.empty() && l.back() == ',') cells.emplace_back();
    return cells;
  };
  const std::vector<std::string> header = split(line);
  std::vector<std::size_t> index;
  for (const std::string& n : names) {
    std::size_t i = 0;
    while (i < header.size() && header[i] != n) ++i;
    REQUIRE(i < header.size());
    index.push_back(i);
  }
  std::vector<std::vector<std::string>> rows;
  while (std::getline(in, line)) {
    const std::vector<std::string> cells = split(line);
    std::vector<std::string> row;
    for (std::size_t i : index) row.push_back(i < cells.size() ? cells[i] : std::string());
    rows.push_back(row);
  }
  return rows;
}

// The rms error of slant-replay's valid heights against the truth's hag_m, scan by scan.
double replay_height_rms(const std::string& slog, const std::string& truth,
                         const std::string& config, const std::string& tag) {
  const std::string out_csv = kOut + tag + ".csv";
  const Run r = run(kReplay,
                    "'" + slog + "' --csv '" + out_csv + "'" +
                        (config.empty() ? std::string() : " --config '" + config + "'"),
                    tag);
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto got = csv_columns(out_csv, {"scan", "height_m", "height_valid"});
  const auto want = csv_columns(truth, {"scan", "hag_m"});
  REQUIRE(got.size() == want.size());
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    REQUIRE(got[i][0] == want[i][0]);
    if (got[i][2] != "1" || got[i][1].empty()) continue;
    const double e = std::stod(got[i][1]) - std::stod(want[i][1]);
    sum += e * e;
    ++n;
  }
  REQUIRE(n > static_cast<int>(got.size()) / 2);
  return std::sqrt(sum / n);
}

}  // namespace

TEST_CASE("slant-calibrate: calib-nav-late (attitude 20 ms late, sway): the navigation's time "
          "offset within 3 ms, and replaying with it lowers the height error") {
  const std::string slog = kOut + "navlate.slog", truth = kOut + "navlate_truth.csv";
  const Run sim = run(kSim,
                      "'" + kSource + "scenarios/calib-nav-late.toml' --out '" + slog +
                          "' --truth '" + truth + "'",
                      "navlate_sim");
  INFO(sim.err);
  REQUIRE(sim.code == 0);
  const Run r = calibrate(slog, "", "navlate");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());
  const auto offset = estimate(r.out, "nav_time_offset_ms");
  REQUIRE(offset);
  CHECK(std::abs(offset->value - 20.0) < 3.0);
  CHECK(offset->configured == 0.0);
  CHECK(offset->sigma > 0.0);
  CHECK(offset->sigma < 3.0);
  CHECK(has(r.out, "# set this key in the [pipeline] table of the configuration\n[pipeline]\n"));
  // The mount is still there, fitted with the offset applied.
  const auto kappa = estimate(r.out, "kappa_deg");
  REQUIRE(kappa);
  CHECK(std::abs(kappa->value - 12.0) < 0.1);
  // The printed text loads, and sets the key.
  slant::Config loaded;
  REQUIRE_NOTHROW(slant::apply_config(r.out, "slant-calibrate output", loaded));
  CHECK(loaded.pipeline.nav_time_offset_ms == Approx(offset->value).margin(1e-9));

  // The key applied in slant-replay: the attitude 20 ms late costs height accuracy in sway.
  const std::string config = kOut + "navlate_offset.toml";
  write_text(config, "[pipeline]\nnav_time_offset_ms = " + std::to_string(offset->value) + "\n");
  const double without = replay_height_rms(slog, truth, "", "navlate_replay0");
  const double with = replay_height_rms(slog, truth, config, "navlate_replay1");
  INFO("height rms without " << without << " m, with " << with << " m");
  CHECK(without > 0.02);
  CHECK(with < 0.98 * without);
}

TEST_CASE("slant-calibrate: level flight without sway: the time offset is not observable") {
  const std::string slog = record("scenarios/calib-level.toml", "level_offset");
  const Run r = calibrate(slog, "", "level_offset");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK_FALSE(estimate(r.out, "nav_time_offset_ms"));
  CHECK(has(r.out, "# nav_time_offset_ms left out: not observable in this flight"));
  CHECK(has(r.out, "the attitude hardly changed"));
  CHECK(has(r.out, "keep the configured 0.00"));
  // --no-time-offset: no [pipeline] table at all.
  const Run off = calibrate(slog, "--no-time-offset", "level_no_offset");
  REQUIRE(off.code == 0);
  CHECK_FALSE(has(off.out, "[pipeline]"));
  CHECK_FALSE(has(off.out, "nav_time_offset_ms"));
}

TEST_CASE("slant-calibrate: calib-flat with kappa 10.5 / roll 1.0 configured (true 12 / 0): "
          "both within 0.1 deg") {
  const std::string slog = record("scenarios/calib-flat.toml", "flat");
  const Run r = calibrate_mount(slog, wrong("flat"), "flat");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());
  const auto kappa = estimate(r.out, "kappa_deg"), roll = estimate(r.out, "roll_deg");
  REQUIRE(kappa);
  REQUIRE(roll);
  CHECK(std::abs(kappa->value - 12.0) < 0.1);
  CHECK(std::abs(roll->value - 0.0) < 0.1);
  CHECK(kappa->configured == 10.5);
  CHECK(roll->configured == 1.0);
  // Not absurd: the truth within 4 sigma, and sigma neither zero nor huge.
  CHECK(std::abs(kappa->value - 12.0) < 4.0 * kappa->sigma);
  CHECK(std::abs(roll->value) < 4.0 * roll->sigma);
  CHECK(kappa->sigma > 0.005);
  CHECK(kappa->sigma < 0.1);
  CHECK(roll->sigma > 0.005);
  CHECK(roll->sigma < 0.1);
  // 4 deg of sway do not show the lever arm's z; one heading leaves the cross slope unknown.
  CHECK(has(r.out, "# lever_arm_m z not estimated: not observable in this flight"));
  CHECK(has(r.out, "level toward east (assumed)"));
  CHECK_FALSE(has(r.out, "\nlever_arm_m"));
  check_loads(r.out, kappa->value, roll->value);
}

TEST_CASE("slant-calibrate: calib-mirror with the mirror 2 cm off and untilted configured "
          "(true 5 cm, 1 deg forward, 0.5 deg left): its range and tilts") {
  const std::string slog = record("scenarios/calib-mirror.toml", "mirror");
  const std::string config = kOut + "mirror_config.toml";
  write_text(config, "[mount]\nkappa_deg = 12.0\nmirror_steps = [1061, 1080]\nmirror_range_m = 0.03\n"
                     "mirror_tilt_deg = [0.0, 0.0]\n");
  const Run r = calibrate_mount(slog, "--config '" + config + "'", "mirror");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK(has(r.out, "\nmirror_steps = [1061, 1080]  # as configured\n"));
  const auto range = estimate(r.out, "mirror_range_m");
  REQUIRE(range);
  CHECK(range->configured == 0.03);
  CHECK(std::abs(range->value - 0.05) < 0.015);
  CHECK(std::abs(range->value - 0.05) < 4.0 * range->sigma);
  CHECK(range->sigma < 0.01);
  const std::regex tilt_line("\nmirror_tilt_deg = \\[([-0-9.]+), ([-0-9.]+)\\]  # ±([0-9.]+), ±([0-9.]+), configured");
  std::smatch m;
  REQUIRE(std::regex_search(r.out, m, tilt_line));
  const double forward = std::stod(m[1]), right = std::stod(m[2]);
  CHECK(std::abs(forward - 1.0) < 4.0 * std::stod(m[3]));
  CHECK(std::abs(right + 0.5) < 4.0 * std::stod(m[4]));
  CHECK(std::abs(forward - 1.0) < 0.8);
  CHECK(std::abs(right + 0.5) < 0.8);
  // Pasted into a configuration, the table keeps the mirror, at the estimate.
  slant::Config c;
  REQUIRE_NOTHROW(slant::apply_config(r.out, "slant-calibrate output", c));
  CHECK(c.pipeline.mount.mirror.first_step == 1061);
  CHECK(c.pipeline.mount.mirror.range_m == Approx(range->value).margin(1e-9));
  CHECK(c.pipeline.mount.mirror.tilt_forward_rad * slant::kRadToDeg == Approx(forward).margin(1e-9));
}

TEST_CASE("slant-calibrate: with the true mount configured (the recording's meta) "
          "the corrections are ~0") {
  const std::string slog = record("scenarios/calib-flat.toml", "true");
  const Run r = calibrate_mount(slog, "", "true");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK(has(r.out, "configured mount from the recording's meta [mount]"));
  const auto kappa = estimate(r.out, "kappa_deg"), roll = estimate(r.out, "roll_deg");
  REQUIRE(kappa);
  REQUIRE(roll);
  CHECK(kappa->configured == 12.0);
  CHECK(roll->configured == 0.0);
  CHECK(std::abs(kappa->value - kappa->configured) < 0.1);
  CHECK(std::abs(roll->value - roll->configured) < 0.1);
  CHECK(std::abs(kappa->value - kappa->configured) < 4.0 * kappa->sigma);
  CHECK(std::abs(roll->value - roll->configured) < 4.0 * roll->sigma);

  SECTION("a --config without [mount] keeps the recording's mount") {
    const std::string cfg = kOut + "true_nomount.toml";
    write_text(cfg, "[boxes]\n");
    const Run c = calibrate_mount(slog, "--config '" + cfg + "'", "true_nomount");
    INFO(c.out << c.err);
    REQUIRE(c.code == 0);
    const auto k2 = estimate(c.out, "kappa_deg");
    REQUIRE(k2);
    CHECK(k2->configured == 12.0);
    CHECK(k2->value == kappa->value);
  }
}

TEST_CASE("slant-calibrate: level flight at one height: the lever arm and kappa are "
          "not observable") {
  const std::string slog = record("scenarios/calib-level.toml", "level");
  const Run r = calibrate_mount(slog, wrong("level"), "level");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK(has(r.out, "# lever_arm_m z not estimated: not observable in this flight"));
  CHECK(has(r.out, "only through the cosine of the tilt"));
  CHECK(has(r.out, "# kappa_deg left out: not observable in this flight"));
  CHECK(has(r.out, "kappa error looks like a shift of the ground's height"));
  CHECK(has(r.out, "keep the configured 10.500"));
  CHECK_FALSE(estimate(r.out, "kappa_deg"));
  // The roll shows across the scan line.
  const auto roll = estimate(r.out, "roll_deg");
  REQUIRE(roll);
  CHECK(std::abs(roll->value) < 0.1);
  // Loads: the left-out kappa keeps the default of a file without it.
  check_loads(r.out, 12.0, roll->value);
}

TEST_CASE("slant-calibrate: calib-sloped (2 deg cross slope, out and back): "
          "slope, kappa and roll") {
  const std::string slog = record("scenarios/calib-sloped.toml", "sloped");
  const Run r = calibrate_mount(slog, wrong("sloped"), "sloped");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  const auto kappa = estimate(r.out, "kappa_deg"), roll = estimate(r.out, "roll_deg");
  REQUIRE(kappa);
  REQUIRE(roll);
  CHECK(std::abs(kappa->value - 12.0) < 0.1);
  CHECK(std::abs(roll->value) < 0.1);
  std::smatch m;
  const std::regex east("rising ([-0-9.]+) deg \\(±([0-9.]+)\\) toward east");
  REQUIRE(std::regex_search(r.out, m, east));
  CHECK(std::abs(std::stod(m[1]) - 2.0) < 0.1);
  CHECK(std::abs(std::stod(m[1]) - 2.0) < 4.0 * std::stod(m[2]));

  SECTION("--ground level over sloped ground: the returns do not lie on one level plane") {
    const Run l = calibrate_mount(slog, "--ground level " + wrong("sloped"), "sloped_level");
    INFO(l.out << l.err);
    REQUIRE(l.code == 0);
    CHECK(has(l.out, "level toward east (--ground level)"));
    CHECK(has(l.out, "the ground may not be flat or level"));
  }
}

TEST_CASE("slant-calibrate: calibration-flat (kappa 13.5) with the eval's "
          "wrong mount (12.0 / 1.0)") {
  const std::string slog = record("scenarios/calibration-flat.toml", "eval_mount");
  const std::string config = kSource + "tools/eval/calibration-wrong-mount.toml";
  const Run r = calibrate_mount(slog, "--config '" + config + "'", "eval_mount");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  const auto kappa = estimate(r.out, "kappa_deg"), roll = estimate(r.out, "roll_deg");
  REQUIRE(kappa);
  REQUIRE(roll);
  CHECK(kappa->configured == 12.0);
  CHECK(roll->configured == 1.0);
  CHECK(std::abs(kappa->value - 13.5) < 0.1);
  CHECK(std::abs(roll->value) < 0.1);
  CHECK(std::abs(kappa->value - 13.5) < 4.0 * kappa->sigma);
  // The pillars and the rope are obstacle hits, set aside.
  std::smatch m;
  const std::regex counts("# ([0-9]+) returns, ([0-9]+) of them on the ground plane");
  REQUIRE(std::regex_search(r.out, m, counts));
  CHECK(std::stoll(m[2]) < std::stoll(m[1]));
}

TEST_CASE("slant-calibrate: a damaged recording: one line per damage, the estimate from "
          "what is intact") {
  const std::string slog = record("scenarios/calib-flat.toml", "damaged");
  std::string bytes = read_text(slog);
  REQUIRE(bytes.size() > 100000);
  for (std::size_t at : {bytes.size() / 3, bytes.size() * 2 / 3})
    for (std::size_t i = 0; i < 200; ++i) bytes[at + i] = 'U';
  write_text(slog, bytes);
  const Run r = calibrate_mount(slog, wrong("damaged"), "damaged");
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK(count_lines(r.err) == 2);
  CHECK(r.err.find("slant-calibrate: " + slog + ": " + slog + ": byte ") == 0);
  const auto kappa = estimate(r.out, "kappa_deg");
  REQUIRE(kappa);
  CHECK(std::abs(kappa->value - 12.0) < 0.1);
}

TEST_CASE("slant-calibrate: a recording without navigation: exit 1, one line saying why") {
  const std::string full = record("scenarios/calib-flat.toml", "nonav_full");
  const std::string slog = kOut + "nonav.slog";
  {
    slant::slog::Reader reader;
    REQUIRE(reader.open(full).ok);
    slant::slog::Writer writer;
    REQUIRE(writer.open(slog, reader.meta()).ok());
    slant::slog::Record rec;
    while (reader.next(rec))
      if (rec.channel == slant::slog::Channel::kScannerRx)
        REQUIRE(writer.append(rec.channel, rec.t_ns, rec.payload.data(), rec.payload.size()).ok());
    REQUIRE(writer.close().ok());
  }
  const Run r = calibrate(slog, "", "nonav");
  INFO(r.out << r.err);
  CHECK(r.code == 1);
  CHECK(r.out.empty());
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find("slant-calibrate: " + slog +
                   ": nothing to calibrate from: too few ground returns with navigation") == 0);
}

TEST_CASE("slant-calibrate: bad usage exits 2") {
  CHECK(run(kCalibrate, "", "usage_none").code == 2);
  CHECK(run(kCalibrate, "x.slog --no-such-option", "usage_option").code == 2);
  CHECK(run(kCalibrate, "x.slog --ground bumpy", "usage_ground").code == 2);
  CHECK(run(kCalibrate, "x.slog --step-stride 0", "usage_stride").code == 2);
  const Run help = run(kCalibrate, "--help", "usage_help");
  CHECK(help.code == 0);
  CHECK(has(help.out, "--config"));
}

TEST_CASE("slant-calibrate: an unreadable recording or configuration exits 1 with one line") {
  const Run missing = run(kCalibrate, "/nonexistent/flight.slog", "missing");
  CHECK(missing.code == 1);
  CHECK(count_lines(missing.err) == 1);
  CHECK(missing.err.find("slant-calibrate: /nonexistent/flight.slog") == 0);
  CHECK(missing.out.empty());

  const std::string junk = kOut + "junk.slog";
  write_text(junk, "this is not a recording\n");
  const Run bad = calibrate(junk, "", "junk");
  CHECK(bad.code == 1);
  CHECK(count_lines(bad.err) == 1);
  CHECK(bad.err.find("slant-calibrate: " + junk) == 0);

  const std::string slog = record("scenarios/calib-flat.toml", "badcfg");
  const std::string cfg = kOut + "badcfg.toml";
  write_text(cfg, "[mount]\nkappa_deg = \"twelve\"\n");
  const Run c = calibrate(slog, "--config '" + cfg + "'", "badcfg");
  CHECK(c.code == 1);
  CHECK(count_lines(c.err) == 1);
  CHECK(c.err.find(cfg + ":2") != std::string::npos);
  CHECK(c.err.find("kappa_deg") != std::string::npos);
}
