// slant-emulator SCENARIO.toml (--pty LINK | --tcp HOST:PORT) [--nav-udp HOST:PORT]
//                [--pose-from udp:ADDR:PORT]
//                [--faults SPEC] [--drift-ppm PPM] [--duration S] [--truth CSV] [--verbose]
#include <atomic>
#include <csignal>
#include <cstdio>
#include <exception>
#include <memory>
#include <string>

#include "slant/cli_parse.hpp"
#include "slant/emulator/emulator.hpp"
#include "slant/emulator/pose_from.hpp"
#include "slant/hokuyo/transport.hpp"
#include "slant/sim/scenario.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"A simulated Hokuyo UTM-30LX speaking SCIP 2.0 on a pseudo-terminal or TCP, "
               "in real time, with the simulated navigation as MAVLink over UDP."};
  std::string scenario_path, pty, tcp, nav_udp, faults, truth, pose_from;
  double drift_ppm = 0.0, duration_s = 0.0, latency_ms = 0.0;
  bool verbose = false;
  app.add_option("scenario", scenario_path, "Scenario file (TOML)")->required();
  auto* pty_opt = app.add_option("--pty", pty, "Serve on a pseudo-terminal; LINK becomes a symlink to it");
  auto* tcp_opt = app.add_option("--tcp", tcp, "Serve on TCP HOST:PORT (the -EW sensor uses 10940)");
  pty_opt->excludes(tcp_opt);
  app.add_option("--nav-udp", nav_udp, "Send the navigation solution as MAVLink to HOST:PORT");
  app.add_option("--pose-from", pose_from,
                 "udp:ADDR:PORT: bind it and take the vehicle's pose from an autopilot's "
                 "ATTITUDE_QUATERNION (or ATTITUDE) and LOCAL_POSITION_NED (1/1) instead of "
                 "the scenario's flight (a closed loop, e.g. with ArduPilot SITL)");
  app.add_option("--faults", faults,
                 "Comma-separated faults: unplug@T[:D], stall@T, hang@T[:D], status@T[:CC], "
                 "reboot@T[:D], burst@T[:D], reset@T, corrupt=RATE, seed=N, tm-mode "
                 "(T, D in seconds)");
  auto* drift_opt =
      app.add_option("--drift-ppm", drift_ppm, "Sensor clock rate error (overrides the scenario)");
  app.add_option("--reply-latency-ms", latency_ms,
                 "Answer commands this late; a second command of the same type sent before "
                 "the answer is refused with 0B (default 0: at once)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--duration", duration_s, "Stop after this many seconds (default: run until killed)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--truth", truth,
                 "Write a CSV line per scan sent: sensor_time_ms,host_t_step0_ns,first_step,"
                 "last_step,count,front_mm,value_sum");
  app.add_flag("--verbose", verbose, "Say on stderr when the link changes");
  if (auto code = slant::parse_command_line(app, argc, argv)) return *code;
  if (pty.empty() == tcp.empty()) {
    std::fprintf(stderr, "slant-emulator: give exactly one of --pty LINK or --tcp HOST:PORT\n");
    return 2;
  }

  slant::emulator::EmulatorConfig cfg;
  try {
    cfg.faults = slant::emulator::parse_faults(faults);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slant-emulator: %s\n", e.what());
    return 2;
  }
  if (!tcp.empty()) {
    cfg.use_tcp = true;
    if (!slant::hokuyo::split_host_port(tcp, cfg.tcp_host, cfg.tcp_port, true)) {
      std::fprintf(stderr, "slant-emulator: --tcp: '%s' is not HOST:PORT\n", tcp.c_str());
      return 2;
    }
  }
  cfg.pty_link = pty;
  cfg.nav_udp = nav_udp;
  if (*drift_opt) cfg.drift_ppm = drift_ppm;
  cfg.verbose = verbose;
  cfg.truth_path = truth;
  cfg.reply_latency_ns = static_cast<std::int64_t>(latency_ms * 1e6);
  std::unique_ptr<slant::emulator::UdpPoseSource> pose_source;
  try {
    cfg.scenario = slant::sim::load_scenario(scenario_path);
    if (!pose_from.empty()) {
      pose_source = std::make_unique<slant::emulator::UdpPoseSource>(pose_from);
      slant::emulator::UdpPoseSource* source = pose_source.get();
      cfg.pose_override = source;
      cfg.on_start = [source](std::int64_t host_start_ns) { source->set_host_start(host_start_ns); };
      // The autopilot flies, for as long as it likes: the scenario gives the world.
      cfg.scenario.duration_s = 86000.0;
      std::printf("slant-emulator: pose from %s\n", pose_from.c_str());
    }
    slant::emulator::Emulator emulator(std::move(cfg));
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    std::signal(SIGPIPE, SIG_IGN);
    std::printf("slant-emulator: UTM-30LX on %s\n", emulator.link_description().c_str());
    std::fflush(stdout);
    emulator.run(g_stop, duration_s);
    const auto s = emulator.stats();
    std::printf("slant-emulator: %llu scans sent, %llu dropped, %llu bytes, %llu corrupted\n",
                static_cast<unsigned long long>(s.scans_sent),
                static_cast<unsigned long long>(s.scans_dropped),
                static_cast<unsigned long long>(s.bytes_sent),
                static_cast<unsigned long long>(s.bytes_corrupted));
    std::printf("slant-emulator: scans offered: %llu intact, %llu damaged; %llu queued but not "
                "sent\n",
                static_cast<unsigned long long>(s.scans_offered_intact),
                static_cast<unsigned long long>(s.scans_offered_damaged),
                static_cast<unsigned long long>(s.scans_not_sent));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slant-emulator: %s\n", e.what());
    return 1;
  }
  return 0;
}
