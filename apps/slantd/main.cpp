// slantd — the onboard daemon (specs/cli.md):
//   slantd --config FILE.toml [--record FILE.slog] [--nav-udp ADDR:PORT] [--out-udp HOST:PORT]
//   slantd --sim SCENARIO.toml [--duration S] [...]
//   slantd [--config FILE.toml] [--sim SCENARIO.toml] --print-config
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>

#include <atomic>
#include <cstdio>
#include <memory>
#include <string>

#include "daemon.hpp"
#include "sim_emulator.hpp"
#include "slant/cli_parse.hpp"
#include "slant/config_file.hpp"
#include "slant/geometry.hpp"
#include "slant/hokuyo/transport.hpp"
#include "slant/sim/scenario.hpp"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

// Where the emulator must send navigation so that the socket bound to
// `listen` (port `port`) gets it: the wildcard addresses mean loopback.
std::string nav_target(const std::string& listen, std::uint16_t port) {
  sockaddr_storage a{};
  bool port_given = false;
  if (!slant::mavlink::parse_udp_address(listen, a, port_given)) return "";
  char host[INET6_ADDRSTRLEN] = {};
  if (a.ss_family == AF_INET6) {
    const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
    if (IN6_IS_ADDR_UNSPECIFIED(&v6->sin6_addr)) return "[::1]:" + std::to_string(port);
    ::inet_ntop(AF_INET6, &v6->sin6_addr, host, sizeof host);
    return std::string("[") + host + "]:" + std::to_string(port);
  }
  const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
  if (v4->sin_addr.s_addr == htonl(INADDR_ANY)) return "127.0.0.1:" + std::to_string(port);
  ::inet_ntop(AF_INET, &v4->sin_addr, host, sizeof host);
  return std::string(host) + ":" + std::to_string(port);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "slantd: the onboard daemon. Reads the laser scanner and the navigation solution, runs the "
      "slant pipeline in a fixed-rate loop and publishes height, obstacles and the gate as "
      "MAVLink."};
  std::string config_path, sim_path, record_path, nav_udp, out_udp, sim_faults;
  double duration_s = 0.0;
  bool print_config = false, quiet = false;
  app.add_option("--config", config_path, "Configuration file (TOML; unknown keys are an error)");
  app.add_option("--sim", sim_path,
                 "Run against slant-emulator (a simulated UTM-30LX on a pseudo-terminal and the "
                 "simulated navigation on loopback UDP) flying SCENARIO.toml; the scenario's mount "
                 "is used. Navigation is received on a free loopback port unless --nav-udp says");
  app.add_option("--duration", duration_s,
                 "Stop after this many seconds (default: until SIGINT/SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--record", record_path, "Record every link to FILE.slog (see slog.md)");
  app.add_option("--nav-udp", nav_udp,
                 "Listen for navigation on ADDR:PORT (overrides [links] nav_udp)");
  app.add_option("--out-udp", out_udp, "Send results to HOST:PORT (overrides [links] out_udp)");
  app.add_option("--sim-faults", sim_faults,
                 "With --sim: faults for the emulator (its --faults SPEC, e.g. unplug@8:1)");
  app.add_flag("--print-config", print_config, "Print the effective configuration and exit");
  app.add_flag("--quiet", quiet, "No status line every second (the summary is still printed)");
  if (const auto rc = slant::parse_command_line(app, argc, argv)) return *rc;
  if (!sim_faults.empty() && sim_path.empty()) {
    std::fprintf(stderr, "slantd: --sim-faults needs --sim\n");
    return 2;
  }

  slant::Config config;
  try {
    if (!config_path.empty()) config = slant::load_config(config_path);
  } catch (const slant::ConfigError& e) {
    std::fprintf(stderr, "slantd: %s\n", e.what());
    return 1;
  }
  if (!sim_path.empty()) {
    try {
      const slant::sim::Scenario scenario = slant::sim::load_scenario(sim_path);
      // The simulated scanner is mounted as the scenario says.
      config.pipeline.mount = slant::sim::mount_of(scenario.mount);
      config.scanner.timestamp_at =
          scenario.sensor.timestamp_at == slant::sim::TimestampAt::kRear ? "rear" : "step0";
    } catch (const std::exception& e) {
      std::fprintf(stderr, "slantd: %s\n", e.what());
      return 1;
    }
    config.links.nav_udp = "127.0.0.1:0";
  }
  if (!nav_udp.empty()) config.links.nav_udp = nav_udp;
  if (!out_udp.empty()) config.links.out_udp = out_udp;
  if (!record_path.empty()) config.recording.path = record_path;
  if (print_config) {
    std::fputs(slant::to_toml(config).c_str(), stdout);
    return 0;
  }

  struct sigaction sa{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  slant::daemon::DaemonOptions options;
  options.config = config;
  options.duration_s = duration_s;
  options.print_status = !quiet;
  if (!sim_path.empty()) options.meta_note = "--sim " + sim_path;
  try {
    slant::daemon::Daemon daemon(options);
    std::unique_ptr<slant::daemon::EmulatorProcess> emulator;
    if (!sim_path.empty()) {
      const std::string to = nav_target(config.links.nav_udp, daemon.nav_port());
      emulator = std::make_unique<slant::daemon::EmulatorProcess>(
          slant::daemon::emulator_path(), sim_path, to, sim_faults);
      std::printf("slantd: --sim %s: slant-emulator on %s, navigation to %s\n", sim_path.c_str(),
                  emulator->link().c_str(), to.c_str());
      std::fflush(stdout);
      daemon.set_scanner(std::make_unique<slant::hokuyo::SerialTransport>(emulator->link()));
      slant::daemon::EmulatorProcess* emu = emulator.get();
      daemon.set_watchdog([emu]() -> std::string {
        std::string why;
        if (emu->check_exited(why)) return "--sim: slant-emulator " + why;
        return {};
      });
    } else {
      daemon.set_scanner(slant::daemon::make_transport(config.scanner));
    }
    const int rc = daemon.run(g_stop);
    std::fputs(daemon.summary().c_str(), stdout);
    std::fflush(stdout);
    return rc;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slantd: %s\n", e.what());
    return 1;
  }
}
