// slant-scan (--serial DEVICE | --tcp HOST:PORT) [--scans N] [--intensity]
// Is my scanner alive? Prints the sensor's VV/PP/II answers, then one line per
// scan, and exits 0 after N scans; any link or protocol error is one line and 1.
#include <poll.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>

#include "slant/cli_parse.hpp"
#include "slant/hokuyo/driver.hpp"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

class Printer : public slant::hokuyo::DriverListener {
 public:
  explicit Printer(long wanted) : wanted_(wanted) {}
  void on_scan(const slant::Scan& scan) override {
    if (done()) return;
    const int front_index = (slant::kFrontStep - scan.first_step) / scan.cluster;
    const bool has_front = slant::kFrontStep >= scan.first_step &&
                           slant::kFrontStep <= scan.last_step && front_index < scan.count;
    std::printf("scan %ld ts=%u n=%d front=", printed_, scan.sensor_time_ms, scan.count);
    if (has_front) {
      std::printf("%u", scan.range_mm[static_cast<std::size_t>(front_index)]);
    } else {
      std::printf("-");
    }
    if (scan.has_intensity && has_front) {
      std::printf(" intensity=%u", scan.intensity[static_cast<std::size_t>(front_index)]);
    }
    std::printf("\n");
    ++printed_;
  }
  void on_reply(const slant::hokuyo::ScipReplyInfo& info,
                const slant::hokuyo::ScipReplyLines& lines) override {
    for (const auto& l : lines) {
      std::printf("%.*s %.*s\n", static_cast<int>(slant::hokuyo::command_name(info.command).size()),
                  slant::hokuyo::command_name(info.command).data(),
                  static_cast<int>(l.payload.size()), l.payload.data());
    }
  }
  void on_event(const slant::hokuyo::DriverEvent& e) override {
    if (e.kind == slant::hokuyo::DriverEvent::Kind::kFault && error_.empty()) error_ = e.text;
  }
  bool done() const { return printed_ >= wanted_; }
  const std::string& error() const { return error_; }

 private:
  long wanted_;
  long printed_ = 0;
  std::string error_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Is my scanner alive? Talks SCIP 2.0 to a Hokuyo UTM-30LX and prints its "
               "answers and a line per scan."};
  std::string serial, tcp;
  long scans = 10;
  bool intensity = false;
  double timeout_s = 10.0;
  auto* serial_opt = app.add_option("--serial", serial, "Serial device (USB: /dev/ttyACM0)");
  auto* tcp_opt = app.add_option("--tcp", tcp, "TCP HOST:PORT (UTM-30LX-EW: port 10940)");
  serial_opt->excludes(tcp_opt);
  app.add_option("--scans", scans, "Scans to print before exiting")->check(CLI::PositiveNumber);
  app.add_flag("--intensity", intensity, "Stream ranges and intensities (ME)");
  app.add_option("--timeout", timeout_s, "Give up when not done after this many seconds")
      ->check(CLI::PositiveNumber);
  if (auto code = slant::parse_command_line(app, argc, argv)) return *code;
  if (serial.empty() == tcp.empty()) {
    std::fprintf(stderr, "slant-scan: give exactly one of --serial DEVICE or --tcp HOST:PORT\n");
    return 2;
  }
  std::unique_ptr<slant::hokuyo::Transport> transport;
  if (!serial.empty()) {
    transport = std::make_unique<slant::hokuyo::SerialTransport>(serial);
  } else {
    std::string host;
    std::uint16_t port = 0;
    if (!slant::hokuyo::split_host_port(tcp, host, port)) {
      std::fprintf(stderr, "slant-scan: --tcp: '%s' is not HOST:PORT\n", tcp.c_str());
      return 2;
    }
    transport = std::make_unique<slant::hokuyo::TcpTransport>(host, port);
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGPIPE, SIG_IGN);

  slant::hokuyo::DriverConfig cfg;
  cfg.intensity = intensity;
  Printer printer(scans);
  slant::hokuyo::HokuyoDriver driver(std::move(transport), cfg, printer);
  const std::int64_t start = slant::hokuyo::monotonic_ns();
  const auto limit = static_cast<std::int64_t>(timeout_s * 1e9);
  while (!printer.done() && printer.error().empty() && !g_stop.load()) {
    const std::int64_t now = slant::hokuyo::monotonic_ns();
    if (now - start > limit) {
      std::fprintf(stderr, "slant-scan: %s: %ld of %ld scans after %.0f s (state: %s)\n",
                   driver.transport().name().c_str(), static_cast<long>(driver.stats().scans_delivered),
                   scans, timeout_s, slant::hokuyo::state_name(driver.state()));
      return 1;
    }
    driver.poll(now);
    std::fflush(stdout);
    if (driver.fd() >= 0) {
      pollfd p{driver.fd(), POLLIN, 0};
      ::poll(&p, 1, 5);
    } else {
      ::poll(nullptr, 0, 5);
    }
  }
  driver.stop();
  std::fflush(stdout);
  if (!printer.error().empty()) {
    std::fprintf(stderr, "slant-scan: %s\n", printer.error().c_str());
    return 1;
  }
  return g_stop.load() && !printer.done() ? 1 : 0;
}
