#include "scanner_link.hpp"

#include <poll.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "schedule.hpp"
#include "slant/slog/format.hpp"

namespace slant::daemon {

namespace {

// Hands every byte that crosses the link to the recorder, stamped right at
// the read or write, then passes it on unchanged.
class RecordingTransport final : public hokuyo::Transport {
 public:
  RecordingTransport(std::unique_ptr<hokuyo::Transport> inner, RecordRing& ring,
                     std::atomic<std::uint64_t>& drops)
      : inner_(std::move(inner)), ring_(ring), drops_(drops) {}
  hokuyo::IoResult open() override { return inner_->open(); }
  hokuyo::IoResult finish_open() override { return inner_->finish_open(); }
  void close() override { inner_->close(); }
  bool is_open() const override { return inner_->is_open(); }
  hokuyo::IoResult read(char* buf, std::size_t cap) override {
    const hokuyo::IoResult r = inner_->read(buf, cap);
    if (r.status == hokuyo::IoStatus::kOk && r.bytes > 0) {
      tap(slog::Channel::kScannerRx, buf, r.bytes);
    }
    return r;
  }
  hokuyo::IoResult write(const char* data, std::size_t n) override {
    const hokuyo::IoResult r = inner_->write(data, n);
    if (r.status == hokuyo::IoStatus::kOk && r.bytes > 0) {
      tap(slog::Channel::kScannerTx, data, r.bytes);
    }
    return r;
  }
  int fd() const override { return inner_->fd(); }
  const std::string& name() const override { return inner_->name(); }

 private:
  void tap(slog::Channel channel, const char* data, std::size_t n) {
    if (!ring_.push(static_cast<std::uint8_t>(channel), monotonic_now_ns(), data, n)) {
      drops_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  std::unique_ptr<hokuyo::Transport> inner_;
  RecordRing& ring_;
  std::atomic<std::uint64_t>& drops_;
};

}  // namespace

hokuyo::DriverConfig driver_config(const ScannerConfig& scanner) {
  hokuyo::DriverConfig c;
  c.intensity = scanner.intensity;
  c.timestamp_at_rear = scanner.timestamp_at == "rear";
  c.transfer_delay_ns = static_cast<std::int64_t>(std::llround(scanner.transfer_delay_ms * 1e6));
  c.max_block_ns = 0;  // the scanner thread waits on the descriptor itself
  return c;
}

std::unique_ptr<hokuyo::Transport> make_transport(const ScannerConfig& scanner) {
  const bool serial = !scanner.serial_device.empty();
  const bool tcp = !scanner.tcp_address.empty();
  if (serial == tcp) {
    throw std::runtime_error(serial ? "[scanner]: set only one of 'serial' and 'tcp'"
                                    : "[scanner]: no scanner configured: set 'serial' (e.g. "
                                      "/dev/ttyACM0) or 'tcp' (e.g. 192.168.0.10:10940), "
                                      "or run with --sim SCENARIO");
  }
  if (serial) return std::make_unique<hokuyo::SerialTransport>(scanner.serial_device);
  std::string host;
  std::uint16_t port = 0;
  if (!hokuyo::split_host_port(scanner.tcp_address, host, port)) {
    throw std::runtime_error("[scanner] tcp: '" + scanner.tcp_address + "' is not HOST:PORT");
  }
  return std::make_unique<hokuyo::TcpTransport>(host, port);
}

ScannerLink::ScannerLink(std::unique_ptr<hokuyo::Transport> transport,
                         const hokuyo::DriverConfig& config, const RealtimeConfig& realtime,
                         RecordRing* recording)
    : realtime_(realtime), scans_(kScanQueue), events_(kEventQueue), recording_(recording) {
  link_name_ = transport->name();
  if (recording) {
    transport = std::make_unique<RecordingTransport>(std::move(transport), *recording,
                                                     counters_.record_drops);
  }
  hokuyo::DriverListener& listener = *this;
  driver_ = std::make_unique<hokuyo::HokuyoDriver>(std::move(transport), config, listener);
}

ScannerLink::~ScannerLink() { stop(); }

void ScannerLink::start() {
  stop_.store(false);
  thread_.start("slantd-scanner", [this] { run(); });
}

void ScannerLink::stop() {
  if (!thread_.running()) return;
  stop_.store(true);
  thread_.join();
}

void ScannerLink::run() {
  for (const std::string& line : apply_thread_realtime(realtime_, "scanner")) {
    std::fprintf(stderr, "slantd: %s\n", line.c_str());
  }
  constexpr std::int64_t kMaxWaitNs = 10'000'000;
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t now = monotonic_now_ns();
    driver_->poll(now);
    publish_counters();
    // Wait for input, the driver's next deadline, or 10 ms (to see stop_).
    std::int64_t wait_ns = kMaxWaitNs;
    const std::int64_t due = driver_->next_deadline_ns();
    if (due > 0) wait_ns = std::clamp<std::int64_t>(due - monotonic_now_ns(), 0, kMaxWaitNs);
    const timespec ts{static_cast<time_t>(wait_ns / 1'000'000'000),
                      static_cast<long>(wait_ns % 1'000'000'000)};
    const int fd = driver_->fd();
    if (fd >= 0) {
      pollfd p{fd, POLLIN, 0};
      const int n = ::ppoll(&p, 1, &ts, nullptr);
      // A hung-up tty stays "readable": let the driver see it, but do not spin.
      if (n > 0 && (p.revents & (POLLHUP | POLLERR)) && !(p.revents & POLLIN)) {
        const timespec pause{0, 2'000'000};
        ::nanosleep(&pause, nullptr);
      }
    } else {
      ::nanosleep(&ts, nullptr);
    }
  }
  driver_->stop();
  publish_counters();
}

void ScannerLink::publish_counters() {
  const hokuyo::DriverStats& s = driver_->stats();
  counters_.scans_delivered.store(s.scans_delivered, std::memory_order_relaxed);
  counters_.scans_ignored.store(s.scans_ignored, std::memory_order_relaxed);
  counters_.scans_damaged.store(driver_->parser_counters().scans_rejected,
                                std::memory_order_relaxed);
  counters_.restarts.store(s.restarts, std::memory_order_relaxed);
  counters_.frames_damaged.store(s.scans_damaged, std::memory_order_relaxed);
  counters_.replies_damaged.store(s.replies_damaged, std::memory_order_relaxed);
  counters_.command_retries.store(s.command_retries, std::memory_order_relaxed);
  counters_.driver_state.store(static_cast<std::uint8_t>(driver_->state()),
                               std::memory_order_relaxed);
  counters_.last_fault.store(static_cast<std::uint8_t>(driver_->last_fault()),
                             std::memory_order_relaxed);
  if (!counters_.has_parameters.load(std::memory_order_relaxed) && driver_->has_parameters()) {
    std::snprintf(model_, sizeof model_, "%s", driver_->parameters().model.c_str());
    counters_.has_parameters.store(true, std::memory_order_release);
  }
}

void ScannerLink::on_scan(const Scan& scan) {
  const std::int64_t now = monotonic_now_ns();
  counters_.last_scan_ns.store(now, std::memory_order_relaxed);
  TimedScan* slot = scans_.begin_push();
  if (!slot) {
    counters_.scans_queue_full.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  slot->scan = scan;
  slot->t_arrival_ns = now;
  scans_.commit_push();
}

void ScannerLink::on_event(const hokuyo::DriverEvent& event) {
  if (!events_.push(event)) counters_.events_lost.fetch_add(1, std::memory_order_relaxed);
  // Recorded here, in the order of the scanner traffic around it.
  if (recording_ &&
      !recording_->push(static_cast<std::uint8_t>(slog::Channel::kEvent), monotonic_now_ns(),
                        event.text, std::strlen(event.text))) {
    counters_.record_drops.fetch_add(1, std::memory_order_relaxed);
  }
}

mavlink::ScannerState ScannerLink::state(std::int64_t now_ns, std::int64_t scan_period_ns) const {
  using hokuyo::DriverState;
  const auto s = static_cast<DriverState>(counters_.driver_state.load(std::memory_order_relaxed));
  switch (s) {
    case DriverState::kClosed:
      return counters_.last_fault.load(std::memory_order_relaxed) != 0
                 ? mavlink::ScannerState::kFailed
                 : mavlink::ScannerState::kConnecting;
    case DriverState::kConnecting: return mavlink::ScannerState::kConnecting;
    case DriverState::kStreaming:
      // More than twice the scan period without a scan: stalled.
      return now_ns - counters_.last_scan_ns.load(std::memory_order_relaxed) > 2 * scan_period_ns
                 ? mavlink::ScannerState::kStalled
                 : mavlink::ScannerState::kStreaming;
    default: return mavlink::ScannerState::kStarting;
  }
}

}  // namespace slant::daemon
