// slant-sim end to end: run the program on a scenario, read the recording back
// with the project's own reader and parsers, and check it against the simulator.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <catch2/catch.hpp>
#include <toml++/toml.h>

#include "slant/hokuyo/parser.hpp"
#include "slant/mavlink/nav_decoder.hpp"
#include "slant/sim/simulator.hpp"
#include "slant/slog/reader.hpp"
#include "run_program.hpp"

namespace {

const std::string kSim = std::string(SLANT_BINARY_DIR) + "/bin/slant-sim";
const std::string kScenarios = std::string(SLANT_SOURCE_DIR) + "/scenarios/";
const std::string kOut = std::string(SLANT_BINARY_DIR) + "/tests/test_sim_cli_";

using Run = slant::test::ProgramRun;
using slant::test::read_text;

// Runs slant-sim with `args` in a shell, capturing stdout and stderr.
Run run_sim(const std::string& args, const std::string& tag) {
  return slant::test::run_program(kSim, args, kOut + tag);
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

class CollectScans : public slant::hokuyo::ScipListener {
 public:
  void on_scan(const slant::Scan& scan, const slant::hokuyo::ScipReplyInfo&) override {
    scans.push_back(std::make_unique<slant::Scan>(scan));
  }
  void on_reply(const slant::hokuyo::ScipReplyInfo& info,
                const slant::hokuyo::ScipReplyLines&) override {
    replies.emplace_back(info.echo);
    statuses.emplace_back(info.status);
  }
  void on_error(const slant::hokuyo::ScipError&) override { ++errors; }
  std::vector<std::unique_ptr<slant::Scan>> scans;
  std::vector<std::string> replies, statuses;
  int errors = 0;
};

}  // namespace

TEST_CASE("slant-sim: imav2010 recording reads back: channels, SCIP scans, MAVLink, truth") {
  const std::string slog_path = kOut + "imav2010.slog", truth_path = kOut + "imav2010.csv";
  const Run r = run_sim("'" + kScenarios + "imav2010.toml' --out '" + slog_path + "' --truth '" +
                            truth_path + "'",
                        "ok");
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());
  CHECK(r.out.find("480 scans") != std::string::npos);

  slant::slog::Reader reader;
  const slant::slog::OpenStatus opened = reader.open(slog_path);
  INFO(opened.message);
  REQUIRE(opened.ok);

  // Meta: what a replay needs, and the scenario it came from.
  const toml::table meta = toml::parse(reader.meta());
  CHECK(meta["sensor"]["model"].value_or(std::string()) == "UTM-30LX");
  CHECK(meta["mount"]["kappa_deg"].value_or(0.0) == 12.0);
  CHECK(meta["mount"]["upside_down"].value_or(true) == false);
  CHECK(meta["mount"]["lever_arm_m"].as_array()->size() == 3);
  CHECK(meta["scenario"]["name"].value_or(std::string()) == "imav2010");
  CHECK(meta["scenario"]["seed"].value_or(std::int64_t{0}) == 2010);
  CHECK(meta["scenario"]["file"].value_or(std::string()).find("imav2010.toml") !=
        std::string::npos);

  CollectScans listener;
  slant::hokuyo::ScipParser parser(listener);
  slant::mavlink::NavDecoder nav_decoder;
  slant::mavlink::NavBatch batch;
  std::vector<std::string> commands;
  std::vector<std::int64_t> scan_record_t_ns, nav_t_ns;
  std::vector<slant::AttitudeSample> attitudes;
  std::vector<slant::PositionSample> positions;
  std::int64_t last_t[6] = {0, 0, 0, 0, 0, 0};
  int per_channel[6] = {0, 0, 0, 0, 0, 0};
  slant::slog::Record rec;
  while (reader.next(rec)) {
    const int ch = static_cast<int>(rec.channel);
    REQUIRE(ch >= 1);
    REQUIRE(ch <= 5);
    ++per_channel[ch];
    CHECK(rec.t_ns >= last_t[ch]);
    last_t[ch] = rec.t_ns;
    if (rec.channel == slant::slog::Channel::kScannerTx) {
      commands.emplace_back(rec.text());
    } else if (rec.channel == slant::slog::Channel::kScannerRx) {
      const std::size_t before = listener.scans.size();
      parser.feed(rec.text());
      if (listener.scans.size() > before) scan_record_t_ns.push_back(rec.t_ns);
    } else if (rec.channel == slant::slog::Channel::kNavRx) {
      nav_t_ns.push_back(rec.t_ns);
      nav_decoder.feed(rec.payload.data(), rec.payload.size(), rec.t_ns, batch);
      for (int i = 0; i < batch.attitude_count; ++i) attitudes.push_back(batch.attitude[i]);
      for (int i = 0; i < batch.position_count; ++i) positions.push_back(batch.position[i]);
    }
  }
  CHECK(reader.counters().damaged_regions == 0);

  // Start-up as the real sensor answers it, then one record per scan.
  CHECK(commands == std::vector<std::string>{"QT\n", "VV\n", "PP\n", "II\n", "BM\n",
                                             "MD0000108001000\n"});
  CHECK(per_channel[2] == 6);
  CHECK(per_channel[1] == 6 + 480);
  CHECK(per_channel[3] == 601);
  CHECK(per_channel[4] == 0);
  CHECK(per_channel[5] == 0);
  CHECK(listener.errors == 0);
  CHECK(parser.counters().scans_rejected == 0);
  REQUIRE(listener.replies.size() == 6);
  CHECK(listener.replies[0] == "QT");
  CHECK(listener.replies[2] == "PP");
  CHECK(listener.replies[5] == "MD0000108001000");
  for (const std::string& s : listener.statuses) CHECK(s == "00");
  REQUIRE(listener.scans.size() == 480);
  REQUIRE(scan_record_t_ns.size() == 480);

  // The bytes carry exactly what the simulator computed.
  slant::sim::Simulator sim(slant::sim::load_scenario(kScenarios + "imav2010.toml"));
  auto sim_scan = std::make_unique<slant::sim::SimScan>();
  slant::sim::SimNav sim_nav{};
  slant::sim::Simulator::Event kind{};
  std::size_t scan_i = 0, nav_i = 0;
  int range_mismatches = 0;
  std::vector<int> ground_rays;  // per scan: steps whose range value came from the ground
  while (sim.next(kind, *sim_scan, sim_nav)) {
    if (kind == slant::sim::Simulator::Event::kScan) {
      REQUIRE(scan_i < listener.scans.size());
      const slant::Scan& got = *listener.scans[scan_i];
      CHECK(got.first_step == 0);
      CHECK(got.count == 1081);
      CHECK(got.sensor_time_ms == sim_scan->sensor_time_ms);
      CHECK(scan_record_t_ns[scan_i] == sim_scan->t_last_byte_ns);
      for (std::size_t k = 0; k < 1081; ++k)
        if (got.range_mm[k] != sim_scan->range_mm[k]) ++range_mismatches;
      int on_ground = 0;
      for (std::size_t k = 0; k < 1081; ++k)
        if (sim_scan->hit[k] == slant::sim::World::kHitGround && sim_scan->range_mm[k] > 5)  // 1..5: codes
          ++on_ground;
      ground_rays.push_back(on_ground);
      ++scan_i;
    } else {
      REQUIRE(nav_i < attitudes.size());
      CHECK(nav_t_ns[nav_i] == sim_nav.t_arrival_ns);
      const Eigen::Vector3d p = positions[nav_i].p_ned;
      CHECK(p.x() == Approx(sim_nav.p_ned.x()).margin(1e-5));
      CHECK(p.z() == Approx(sim_nav.p_ned.z()).margin(1e-5));
      CHECK(positions[nav_i].v_ned.x() == Approx(sim_nav.v_ned.x()));
      if (nav_i == 300) CHECK(positions[nav_i].v_ned.x() == Approx(5.0));
      const Eigen::Quaterniond q = slant::quaternion_from_euler(sim_nav.roll_rad, sim_nav.pitch_rad,
                                                                sim_nav.yaw_rad);
      CHECK(attitudes[nav_i].q_ned_body.angularDistance(q) < 1e-6);
      ++nav_i;
    }
  }
  CHECK(range_mismatches == 0);
  CHECK(scan_i == 480);
  CHECK(nav_i == 601);
  CHECK(nav_decoder.counters().frames_ok == 2 * 601);
  CHECK(nav_decoder.counters().total_dropped() == 0);

  // Truth: the header of scenario.md plus ground_rays, one row per scan, t_s = the scan
  // record's time.
  REQUIRE(ground_rays.size() == 480);
  const std::vector<std::string> rows = lines_of(read_text(truth_path));
  REQUIRE(rows.size() == 481);
  CHECK(rows[0] == "t_s,scan,n,e,d,roll_deg,pitch_deg,yaw_deg,hag_m,ground_rays");
  for (std::size_t i = 1; i < rows.size(); ++i) {
    double t_s = 0, n = 0, e = 0, d = 0, roll = 0, pitch = 0, yaw = 0, hag = 0;
    long long scan = -1;
    int on_ground = -1;
    REQUIRE(std::sscanf(rows[i].c_str(), "%lf,%lld,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d", &t_s, &scan, &n,
                        &e, &d, &roll, &pitch, &yaw, &hag, &on_ground) == 10);
    CHECK(scan == static_cast<long long>(i - 1));
    CHECK(on_ground == ground_rays[i - 1]);
    // Level at 3 m, kappa 12 deg: a ray at alpha from the front meets the flat ground at
    // 3 / (cos(alpha) sin(12 deg)), within the 30 m range for |alpha| <= 61.25 deg, i.e.
    // 2 * 245 + 1 = 491 steps; a pillar in the scan line hides a few of them.
    CHECK(on_ground <= 492);
    CHECK(on_ground >= 470);
    CHECK(t_s == Approx(static_cast<double>(scan_record_t_ns[i - 1]) * 1e-9).margin(1e-9));
    CHECK(hag == Approx(3.0).margin(1e-6));
    CHECK(d == Approx(-3.0).margin(1e-6));
  }
}

TEST_CASE("slant-sim: exit codes and one clear line for bad usage and bad scenarios") {
  const Run help = run_sim("--help", "help");
  CHECK(help.code == 0);
  CHECK(help.out.find("--truth") != std::string::npos);

  const Run no_args = run_sim("", "noargs");
  CHECK(no_args.code == 2);
  const Run no_out = run_sim("'" + kScenarios + "imav2010.toml'", "noout");
  CHECK(no_out.code == 2);

  const std::string bad = kOut + "bad.toml";
  {
    std::ofstream f(bad);
    f << "name = \"bad\"\n[sensor]\nrate_hz = 40\nrange_sigma = 0.01\n";
  }
  const Run r = run_sim("'" + bad + "' --out '" + kOut + "bad.slog'", "bad");
  CHECK(r.code == 1);
  const std::vector<std::string> err = lines_of(r.err);
  REQUIRE(err.size() == 1);
  CHECK(err[0].find(bad + ":4:") != std::string::npos);
  CHECK(err[0].find("sensor.range_sigma") != std::string::npos);
  CHECK(err[0].find("unknown key") != std::string::npos);

  const Run missing = run_sim("'" + kOut + "nope.toml' --out '" + kOut + "nope.slog'", "missing");
  CHECK(missing.code == 1);
  CHECK(lines_of(missing.err).size() == 1);
  CHECK(missing.err.find("nope.toml") != std::string::npos);

  const Run unwritable =
      run_sim("'" + kScenarios + "imav2010.toml' --out /nonexistent-dir/x.slog", "unwritable");
  CHECK(unwritable.code == 1);
  CHECK(lines_of(unwritable.err).size() == 1);
  CHECK(unwritable.err.find("/nonexistent-dir/x.slog") != std::string::npos);
}
