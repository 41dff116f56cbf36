// slant-sim SCENARIO.toml --out LOG.slog [--truth TRUTH.csv]
// Flies a scenario and writes what the links would have carried: the scanner's
// SCIP 2.0 bytes (channels 1/2) and the MAVLink navigation datagrams (channel 3),
// stamped with simulation time, plus the truth file of scenario.md (with one more column, ground_rays).
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>
#include <toml++/toml.h>

#include "slant/cli_parse.hpp"
#include "slant/hokuyo/encoder.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/simulator.hpp"
#include "slant/slog/writer.hpp"

namespace {

using slant::sim::Scenario;
using slant::sim::Simulator;
using slant::slog::Channel;

// The start-up exchange is spread over the first part of the clock, before the flight.
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kFirstCommandNs = 10 * kMs;
constexpr std::int64_t kCommandSpacingNs = 10 * kMs;
constexpr std::int64_t kReplyDelayNs = 1 * kMs;
static_assert(kFirstCommandNs + 6 * kCommandSpacingNs < Simulator::kFlightStartNs);

// Steps of a scan whose return (a range value, not a code) came from the ground:
// the truth column ground_rays, which tells the evaluation whether the downward
// rays of that scan met the ground at all.
int ground_rays(const slant::sim::SimScan& scan, const slant::sim::SensorSpec& sn) {
  const auto kLastCode = static_cast<std::uint32_t>(slant::RangeCode::kOther);
  int n = 0;
  for (int k = sn.first_step; k <= sn.last_step; ++k) {
    const auto i = static_cast<std::size_t>(k);
    if (scan.hit[i] == slant::sim::World::kHitGround && scan.range_mm[i] > kLastCode) ++n;
  }
  return n;
}

class Failure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::string meta_text(const Scenario& s) {
  toml::table sensor{{"model", "UTM-30LX"}};
  toml::array lever;
  for (double v : s.mount.lever_arm_m) lever.push_back(v);
  toml::table mount{{"kappa_deg", s.mount.kappa_deg},
                    {"lever_arm_m", lever},
                    {"upside_down", s.mount.upside_down}};
  if (s.mount.mirror_steps[1] >= s.mount.mirror_steps[0]) {
    mount.insert("mirror_steps", toml::array{s.mount.mirror_steps[0], s.mount.mirror_steps[1]});
    mount.insert("mirror_range_m", s.mount.mirror_range_m);
    mount.insert("mirror_tilt_deg", toml::array{s.mount.mirror_tilt_deg[0], s.mount.mirror_tilt_deg[1]});
  }
  toml::table scenario{{"name", s.name},
                       {"seed", static_cast<std::int64_t>(s.seed)},
                       {"file", s.file}};
  if (s.gate.present) {
    scenario.insert("gate_left", toml::array{s.gate.left[0], s.gate.left[1]});
    scenario.insert("gate_right", toml::array{s.gate.right[0], s.gate.right[1]});
  }
  toml::table software{{"writer", "slant-sim"}, {"clock", "simulation time, ns"}};
  toml::table root{{"sensor", sensor}, {"mount", mount}, {"scenario", scenario},
                   {"software", software}};
  std::ostringstream out;
  out << root << "\n";
  return out.str();
}

std::string four_digits(int v) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%04d", v);
  return buf;
}

class RecordingWriter {
 public:
  RecordingWriter(const Scenario& s, const std::string& out_path) : sim_(s), path_(out_path) {
    const slant::slog::WriteStatus st = writer_.open(out_path, meta_text(s));
    if (!st.ok()) throw Failure(slant::slog::describe(st, out_path));
    const slant::sim::SensorSpec& sn = s.sensor;
    md_request_ = "MD" + four_digits(sn.first_step) + four_digits(sn.last_step) + "01" + "0" + "00";
  }

  void write_startup() {
    using namespace slant::hokuyo;
    const Scenario& s = sim_.scenario();
    std::int64_t t = kFirstCommandNs;
    auto exchange = [&](std::string_view command, std::size_t reply_size) {
      if (reply_size == 0) throw Failure("internal: could not encode the reply to " + std::string(command));
      append(Channel::kScannerTx, t, (std::string(command) + "\n").data(), command.size() + 1);
      append(Channel::kScannerRx, t + kReplyDelayNs, buf_.data(), reply_size);
      t += kCommandSpacingNs;
    };
    exchange("QT", encode_reply("QT", "00", nullptr, 0, buf_.data(), buf_.size()));
    exchange("VV", encode_vv_reply("VV", VersionInfo{}, buf_.data(), buf_.size()));
    SensorParameters params;
    params.dmin_mm = static_cast<int>(std::lround(s.sensor.min_range_m * 1000.0));
    params.dmax_mm = static_cast<int>(std::lround(s.sensor.max_range_m * 1000.0));
    params.scan_rpm = static_cast<int>(std::lround(s.sensor.rate_hz * 60.0));
    exchange("PP", encode_pp_reply("PP", params, buf_.data(), buf_.size()));
    SensorState state;
    state.scan_rpm = params.scan_rpm;
    state.time_ms = sim_.sensor_time_at(t + kReplyDelayNs);
    exchange("II", encode_ii_reply("II", state, buf_.data(), buf_.size()));
    exchange("BM", encode_reply("BM", "00", nullptr, 0, buf_.data(), buf_.size()));
    exchange(md_request_, encode_reply(md_request_, "00", nullptr, 0, buf_.data(), buf_.size()));
  }

  void write_flight(std::FILE* truth) {
    const slant::sim::SensorSpec& sn = sim_.scenario().sensor;
    const int count = sn.last_step - sn.first_step + 1;
    std::array<char, 64> echo_buf{};
    // Infinite stream: the echo's nn field stays 00.
    const std::string_view echo =
        slant::hokuyo::scan_echo(md_request_, 0, echo_buf.data(), echo_buf.size());
    if (echo.empty()) throw Failure("internal: no scan echo for " + md_request_);
    slant::mavlink::Sender sender(1, 1);
    auto scan = std::make_unique<slant::sim::SimScan>();
    slant::sim::SimNav nav{};
    Simulator::Event kind{};
    while (sim_.next(kind, *scan, nav)) {
      if (kind == Simulator::Event::kScan) {
        const std::size_t n = slant::hokuyo::encode_scan_reply(
            echo, "99", scan->sensor_time_ms,
            scan->range_mm.data() + sn.first_step, count, 3, nullptr, buf_.data(), buf_.size());
        if (n == 0) throw Failure("internal: could not encode scan " + std::to_string(scans_));
        append(Channel::kScannerRx, scan->t_last_byte_ns, buf_.data(), n);
        if (truth) {
          const auto& p = scan->truth;
          std::fprintf(truth, "%.9f,%lld,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%d\n",
                       static_cast<double>(scan->t_last_byte_ns) * 1e-9,
                       static_cast<long long>(scans_), p.n, p.e, p.d, p.roll_deg, p.pitch_deg,
                       p.yaw_deg, p.hag_m, ground_rays(*scan, sn));
        }
        ++scans_;
      } else {
        // One datagram carrying both messages, as one navigation sample.
        std::size_t n = sender.encode_attitude(
            reinterpret_cast<std::uint8_t*>(buf_.data()), buf_.size(), nav.time_boot_ms,
            static_cast<float>(nav.roll_rad), static_cast<float>(nav.pitch_rad),
            static_cast<float>(nav.yaw_rad), static_cast<float>(nav.rates_frd_rad_s.x()),
            static_cast<float>(nav.rates_frd_rad_s.y()), static_cast<float>(nav.rates_frd_rad_s.z()));
        const std::size_t m = sender.encode_local_position_ned(
            reinterpret_cast<std::uint8_t*>(buf_.data()) + n, buf_.size() - n, nav.time_boot_ms,
            static_cast<float>(nav.p_ned.x()), static_cast<float>(nav.p_ned.y()),
            static_cast<float>(nav.p_ned.z()), static_cast<float>(nav.v_ned.x()),
            static_cast<float>(nav.v_ned.y()), static_cast<float>(nav.v_ned.z()));
        if (n == 0 || m == 0) throw Failure("internal: could not encode navigation frames");
        append(Channel::kNavRx, nav.t_arrival_ns, buf_.data(), n + m);
        ++navs_;
      }
    }
  }

  void close() {
    const slant::slog::WriteStatus st = writer_.close();
    if (!st.ok()) throw Failure(slant::slog::describe(st, path_));
  }

  std::int64_t scans() const { return scans_; }
  std::int64_t navs() const { return navs_; }
  const Simulator& simulator() const { return sim_; }

 private:
  void append(Channel channel, std::int64_t t_ns, const void* data, std::size_t size) {
    const slant::slog::WriteStatus st = writer_.append(channel, t_ns, data, size);
    if (!st.ok()) throw Failure(slant::slog::describe(st, path_));
  }

  Simulator sim_;
  std::string path_;
  slant::slog::Writer writer_;
  std::string md_request_;
  std::array<char, 16384> buf_{};
  std::int64_t scans_ = 0, navs_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Flies a scenario and writes its recording (.slog) and truth file (CSV)."};
  std::string scenario_path, out_path, truth_path;
  app.add_option("SCENARIO", scenario_path, "scenario file (TOML, specs/scenario.md)")->required();
  app.add_option("--out", out_path, "recording to write (.slog)")->required();
  app.add_option("--truth", truth_path, "truth file to write (CSV, one row per scan)");
  if (const auto code = slant::parse_command_line(app, argc, argv)) return *code;

  std::FILE* truth = nullptr;
  try {
    const Scenario scenario = slant::sim::load_scenario(scenario_path);
    RecordingWriter recording(scenario, out_path);
    if (!truth_path.empty()) {
      truth = std::fopen(truth_path.c_str(), "w");
      if (!truth) throw Failure(truth_path + ": cannot open for writing: " + std::strerror(errno));
      std::fputs("t_s,scan,n,e,d,roll_deg,pitch_deg,yaw_deg,hag_m,ground_rays\n", truth);
    }
    recording.write_startup();
    recording.write_flight(truth);
    recording.close();
    if (truth) {
      const bool bad = std::ferror(truth) != 0;
      const int closed = std::fclose(truth);
      truth = nullptr;
      if (bad || closed != 0) throw Failure(truth_path + ": write error");
    }
    std::printf("slant-sim: %s: %lld scans, %lld navigation datagrams, %.2f s of flight -> %s\n",
                scenario.name.c_str(), static_cast<long long>(recording.scans()),
                static_cast<long long>(recording.navs()),
                static_cast<double>(recording.simulator().end_ns() - Simulator::kFlightStartNs) *
                    1e-9,
                out_path.c_str());
    return 0;
  } catch (const std::exception& e) {
    if (truth) std::fclose(truth);
    std::fprintf(stderr, "slant-sim: %s\n", e.what());
    return 1;
  }
}
