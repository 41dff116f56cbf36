// The driver against the emulator, end to end over a real pseudo-terminal and
// real loopback TCP: scans match what the emulator sent, times match its truth,
// and every fault the emulator injects is named and recovered from.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include <catch2/catch.hpp>

#include "slant/emulator/emulator.hpp"
#include "slant/hokuyo/driver.hpp"
#include "slant/sim/scenario.hpp"

// Heap allocations made by this thread (the emulator's thread allocates freely).
// (g++ cannot see that this replacement new and delete are a matched pair.)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
namespace {
thread_local long t_allocations = 0;
}
void* operator new(std::size_t n) {
  ++t_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace slant;
using namespace slant::hokuyo;
using namespace slant::emulator;

namespace {

// A fresh directory for the pty symlink, removed afterwards.
class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/slant-driver-test-XXXXXX";
    const char* d = ::mkdtemp(tmpl);
    REQUIRE(d != nullptr);
    path_ = d;
  }
  ~TempDir() { ::rmdir(path_.c_str()); }
  std::string link() const { return path_ + "/utm"; }

 private:
  std::string path_;
};

EmulatorConfig base_config() {
  EmulatorConfig cfg;
  cfg.scenario = sim::load_scenario(std::string(SLANT_SOURCE_DIR) + "/scenarios/imav2010.toml");
  return cfg;
}

// Runs the emulator in its own thread for the life of the object.
class RunningEmulator {
 public:
  explicit RunningEmulator(EmulatorConfig cfg) : emu_(std::move(cfg)) {
    thread_ = std::thread([this] { emu_.run(stop_); });
  }
  ~RunningEmulator() {
    stop_ = true;
    thread_.join();
  }
  Emulator& operator*() { return emu_; }
  Emulator* operator->() { return &emu_; }

 private:
  Emulator emu_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

struct Received {
  std::uint32_t sensor_time_ms;
  std::int64_t t_step0_ns;
  std::int64_t received_ns;
  int count, first_step, last_step;
  std::uint32_t front_mm;
  std::uint64_t value_sum;
  bool has_intensity;
  bool intensity_positive;
};

class Recorder : public DriverListener {
 public:
  void on_scan(const Scan& s) override {
    Received r{s.sensor_time_ms, s.t_step0_ns, monotonic_ns(), s.count, s.first_step, s.last_step,
               0, 0, s.has_intensity, false};
    for (int i = 0; i < s.count; ++i) {
      const auto k = static_cast<std::size_t>(i);
      r.value_sum += s.range_mm[k];
      if (s.step_of(i) == kFrontStep) r.front_mm = s.range_mm[k];
      if (s.has_intensity && s.range_mm[k] >= 23 && s.intensity[k] > 0) r.intensity_positive = true;
    }
    scans.push_back(r);
  }
  void on_event(const DriverEvent& e) override {
    events.push_back(e);
    UNSCOPED_INFO("event: " << e.text);
  }
  std::vector<Received> scans;
  std::vector<DriverEvent> events;

  long faults(DriverFault f) const {
    return std::count_if(events.begin(), events.end(), [f](const DriverEvent& e) {
      return e.kind == DriverEvent::Kind::kFault && e.fault == f;
    });
  }
  long streaming_events() const {
    return std::count_if(events.begin(), events.end(), [](const DriverEvent& e) {
      return e.kind == DriverEvent::Kind::kStreaming;
    });
  }
  // First scan received after host time t.
  std::int64_t first_scan_after(std::int64_t t) const {
    for (const Received& r : scans) {
      if (r.received_ns > t) return r.received_ns;
    }
    return -1;
  }
};

// The daemon's way: poll() whenever the fd is readable, at least every 5 ms.
void drive(HokuyoDriver& d, double seconds) {
  const std::int64_t end = monotonic_ns() + static_cast<std::int64_t>(seconds * 1e9);
  while (monotonic_ns() < end) {
    d.poll(monotonic_ns());
    pollfd p{d.fd(), POLLIN, 0};
    ::poll(&p, d.fd() >= 0 ? 1 : 0, 5);
  }
}

struct Match {
  long matched = 0, unmatched = 0, wrong = 0;
  std::vector<double> time_errors_ms;
};

Match compare(const Recorder& rec, const Emulator& emu) {
  Match m;
  for (const Received& r : rec.scans) {
    ScanTruth t;
    if (!emu.find_truth(r.sensor_time_ms, t)) {
      ++m.unmatched;
      continue;
    }
    ++m.matched;
    if (t.sent.count != r.count || t.sent.value_sum != r.value_sum ||
        t.sent.front_mm != r.front_mm || t.sent.first_step != r.first_step) {
      ++m.wrong;
    }
    m.time_errors_ms.push_back(static_cast<double>(r.t_step0_ns - t.host_t_step0_ns) * 1e-6);
  }
  return m;
}

double fraction_within(const std::vector<double>& errors, double bound_ms) {
  if (errors.empty()) return 0.0;
  const auto n = std::count_if(errors.begin(), errors.end(),
                               [bound_ms](double e) { return std::fabs(e) <= bound_ms; });
  return static_cast<double>(n) / static_cast<double>(errors.size());
}

double median_abs(std::vector<double> e) {
  if (e.empty()) return 1e9;
  for (double& x : e) x = std::fabs(x);
  std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(e.size() / 2), e.end());
  return e[e.size() / 2];
}


// The common set-up of the fault tests: the emulator on a pty in a fresh
// directory, with the given faults, and a driver with default settings on it.
struct PtyRig {
  explicit PtyRig(const std::string& faults)
      : emu(pty_config(dir, faults)),
        driver(std::make_unique<SerialTransport>(dir.link()), DriverConfig{}, rec) {}
  static EmulatorConfig pty_config(const TempDir& d, const std::string& faults) {
    EmulatorConfig cfg = base_config();
    cfg.pty_link = d.link();
    cfg.faults = parse_faults(faults);
    return cfg;
  }
  const TempDir dir;
  RunningEmulator emu;
  Recorder rec;
  HokuyoDriver driver;
};

}  // namespace

TEST_CASE("driver: end to end over a real pty, clock drifting +100 ppm") {
  const TempDir dir;
  EmulatorConfig cfg = base_config();
  cfg.pty_link = dir.link();
  cfg.drift_ppm = 100.0;
  RunningEmulator emu(cfg);
  Recorder rec;
  HokuyoDriver d(std::make_unique<SerialTransport>(dir.link()), DriverConfig{}, rec);
  drive(d, 4.0);
  const Match m = compare(rec, *emu);
  INFO("scans " << rec.scans.size() << " matched " << m.matched << " median |dt| "
                << median_abs(m.time_errors_ms) << " ms, within 1 ms "
                << fraction_within(m.time_errors_ms, 1.0) << ", TM1 samples used "
                << d.stats().sync_samples_used << ", shortest round trip "
                << d.stats().sync_shortest_round_trip_ns / 1000 << " us");
  CHECK(d.streaming());
  CHECK(rec.streaming_events() == 1);
  CHECK(rec.scans.size() >= 100);  // ~3.7 s of 40 Hz on a loaded machine
  CHECK(m.unmatched == 0);
  CHECK(m.wrong == 0);
  CHECK(d.parameters().amax == 1080);
  CHECK(d.stats().sync_samples_used >= 3);
  CHECK(median_abs(m.time_errors_ms) < 1.0);
  CHECK(fraction_within(m.time_errors_ms, 1.0) > 0.9);
  // Consecutive scans, none missing: 25 sensor ms apart.
  long gaps = 0;
  for (std::size_t i = 1; i < rec.scans.size(); ++i) {
    if (rec.scans[i].sensor_time_ms - rec.scans[i - 1].sensor_time_ms != 25) ++gaps;
  }
  CHECK(gaps == 0);
  CHECK(rec.faults(DriverFault::kNone) == 0);
  CHECK(rec.events.size() == 1);  // just "streaming"
  d.stop();
}

TEST_CASE("driver: end to end over loopback TCP with intensities, clock drifting -100 ppm") {
  EmulatorConfig cfg = base_config();
  cfg.use_tcp = true;
  cfg.tcp_port = 0;
  cfg.drift_ppm = -100.0;
  RunningEmulator emu(cfg);
  Recorder rec;
  DriverConfig dc;
  dc.intensity = true;
  HokuyoDriver d(std::make_unique<TcpTransport>("127.0.0.1", emu->tcp_port()), dc, rec);
  drive(d, 3.0);
  const Match m = compare(rec, *emu);
  INFO("scans " << rec.scans.size() << " median |dt| " << median_abs(m.time_errors_ms) << " ms");
  CHECK(d.streaming());
  CHECK(rec.scans.size() >= 70);
  CHECK(m.unmatched == 0);
  CHECK(m.wrong == 0);
  CHECK(std::all_of(rec.scans.begin(), rec.scans.end(), [](const Received& r) {
    return r.has_intensity && r.intensity_positive && r.count == 1081;
  }));
  CHECK(median_abs(m.time_errors_ms) < 1.0);
  d.stop();
}

TEST_CASE("driver: unplug and replug - fault named, streaming again within 1 s") {
  PtyRig rig("unplug@1.5:1.0");
  RunningEmulator& emu = rig.emu;
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 4.5);
  const auto link = emu->link_events();
  std::int64_t replug = -1;
  for (const LinkEvent& e : link) {
    if (e.kind == LinkEvent::Kind::kReplugged) replug = e.host_ns;
  }
  REQUIRE(replug > 0);
  const std::int64_t back = rec.first_scan_after(replug);
  INFO("first scan " << (back - replug) / 1'000'000 << " ms after replug");
  CHECK(rec.faults(DriverFault::kUnplugged) == 1);
  REQUIRE(back > 0);
  CHECK(back - replug < 1'000'000'000);
  CHECK(rec.streaming_events() == 2);
  CHECK(d.streaming());
  CHECK(compare(rec, *emu).wrong == 0);
}

TEST_CASE("driver: corrupted bytes - zero corrupted scans accepted, rejections counted") {
  PtyRig rig("corrupt=5e-5,seed=3");
  RunningEmulator& emu = rig.emu;
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 5.0);
  const Match m = compare(rec, *emu);
  const ScipCounters& pc = d.parser_counters();
  INFO("scans " << rec.scans.size() << ", rejected " << pc.scans_rejected << ", corrupted bytes "
                << emu->stats().bytes_corrupted);
  CHECK(emu->stats().bytes_corrupted > 5);
  CHECK(rec.scans.size() >= 80);
  CHECK(m.wrong == 0);       // every accepted scan is what the emulator sent
  CHECK(m.unmatched == 0);
  CHECK(pc.scans_rejected + pc.resyncs > 0);
  // Nothing lost silently: sent = accepted + counted losses (rejected, junk runs,
  // or sent before the stream was up / after the test stopped reading).
  CHECK(static_cast<long>(emu->stats().scans_sent) - static_cast<long>(rec.scans.size()) >=
        static_cast<long>(pc.scans_rejected) - 2);
}

TEST_CASE("driver: sustained noise (byte error rate 1e-3) - streaming goes on, no restart") {
  // At 1e-3 about 3.5 % of the 3.3 kB scans arrive intact: every other frame is
  // damaged, which is noise, not a stall.
  PtyRig rig("corrupt=1e-3,seed=11");
  RunningEmulator& emu = rig.emu;
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 8.0);
  const Match m = compare(rec, *emu);
  const EmulatorStats es = emu->stats();
  const DriverStats& ds = d.stats();
  INFO("intact offered " << es.scans_offered_intact << ", damaged offered "
                         << es.scans_offered_damaged << ", delivered " << rec.scans.size()
                         << ", damaged counted " << ds.scans_damaged << ", restarts " << ds.restarts
                         << ", retries " << ds.command_retries);
  CHECK(d.streaming());
  CHECK(rec.streaming_events() == 1);
  CHECK(ds.restarts == 0);
  CHECK(rec.faults(DriverFault::kStreamStalled) == 0);
  CHECK(rec.faults(DriverFault::kTimeout) == 0);
  CHECK(m.wrong == 0);  // never a damaged scan
  CHECK(m.unmatched == 0);
  CHECK(es.scans_offered_damaged > 100);
  CHECK(ds.scans_damaged >= es.scans_offered_damaged * 9 / 10);
  // Every intact scan offered once streaming was used (the last may still be in flight).
  CHECK(static_cast<long>(rec.scans.size()) >= static_cast<long>(es.scans_offered_intact) - 2);
  CHECK(rec.faults(DriverFault::kChecksumErrors) == 1);  // said once, not every second
}

TEST_CASE("driver: silence on a noisy link is still a stall, detected within the stall timeout") {
  const std::int64_t t0 = monotonic_ns();
  PtyRig rig("corrupt=3e-4,seed=5,stall@2.5");
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 4.5);
  const auto stalled = std::find_if(rec.events.begin(), rec.events.end(), [](const DriverEvent& e) {
    return e.fault == DriverFault::kStreamStalled;
  });
  REQUIRE(stalled != rec.events.end());
  // The emulator's clock starts after t0: the delay is at least what is printed.
  const double after_ms = static_cast<double>(stalled->t_ns - (t0 + 2'500'000'000)) * 1e-6;
  INFO("stall named " << after_ms << " ms after the stream stopped (timeout 300 ms): "
                      << stalled->text);
  CHECK(after_ms >= 250.0);
  CHECK(after_ms <= 700.0);
  CHECK(rec.faults(DriverFault::kStreamStalled) == 1);
  CHECK(rec.streaming_events() == 2);
  CHECK(rec.first_scan_after(stalled->t_ns) > 0);
  CHECK(d.streaming());
}

TEST_CASE("driver: a damaged answer to a command is asked again, no time-out") {
  // Bursts over the start-up sequence: the answers to QT, VV, PP, II, TM, BM
  // and MD come damaged now and then.
  PtyRig rig("corrupt=3e-3,seed=2");
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 3.0);
  const DriverStats& ds = d.stats();
  INFO("replies damaged " << ds.replies_damaged << ", retries " << ds.command_retries
                          << ", restarts " << ds.restarts);
  CHECK(ds.replies_damaged >= 1);
  CHECK(ds.command_retries >= 1);
  CHECK(rec.faults(DriverFault::kTimeout) == 0);
  CHECK(ds.restarts == 0);
  CHECK(d.streaming());
  CHECK(rec.streaming_events() == 1);
  CHECK(d.parameters().amax == 1080);  // PP read right despite the noise
}

TEST_CASE("driver: a sensor that reboots mid-stream - streaming again within 2 s of its return") {
  PtyRig rig("reboot@1.5:1.0");
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  const std::int64_t t0 = monotonic_ns();
  drive(d, 5.0);
  REQUIRE(rec.faults(DriverFault::kStreamStalled) == 1);
  // The sensor is back 2.5 s after the emulator started (which is after t0).
  const std::int64_t back = rec.first_scan_after(t0 + 2'500'000'000);
  REQUIRE(back > 0);
  INFO("first scan " << (back - t0 - 2'500'000'000) / 1'000'000 << " ms after the sensor was back");
  CHECK(back - (t0 + 2'500'000'000) < 2'000'000'000);
  CHECK(rec.streaming_events() == 2);
  CHECK(d.streaming());
  CHECK(compare(rec, *rig.emu).wrong == 0);
}

TEST_CASE("driver: a sensor left in time-adjust mode is brought back (QT 0E -> TM2)") {
  PtyRig rig("tm-mode");
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 1.5);
  CHECK(d.streaming());
  CHECK(rec.scans.size() >= 20);
  const bool noted = std::any_of(rec.events.begin(), rec.events.end(), [](const DriverEvent& e) {
    return e.kind == DriverEvent::Kind::kNote && std::string(e.text).find("0E") != std::string::npos;
  });
  CHECK(noted);
}

TEST_CASE("driver: error status and a silent stall are named and recovered") {
  PtyRig rig("status@1.5:21,stall@3.0");
  RunningEmulator& emu = rig.emu;
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 5.0);
  CHECK(rec.faults(DriverFault::kErrorStatus) == 1);
  CHECK(rec.faults(DriverFault::kStreamStalled) == 1);
  const auto it = std::find_if(rec.events.begin(), rec.events.end(), [](const DriverEvent& e) {
    return e.fault == DriverFault::kErrorStatus;
  });
  REQUIRE(it != rec.events.end());
  CHECK(std::string(it->text).find("status 21") != std::string::npos);
  CHECK(rec.streaming_events() == 3);
  CHECK(d.streaming());
  const auto stalled = std::find_if(rec.events.begin(), rec.events.end(), [](const DriverEvent& e) {
    return e.fault == DriverFault::kStreamStalled;
  });
  REQUIRE(stalled != rec.events.end());
  CHECK(rec.first_scan_after(stalled->t_ns) > 0);  // streaming again after the stall
  CHECK(compare(rec, *emu).wrong == 0);
}

TEST_CASE("driver: a hardware-fault status is cleared with RS") {
  PtyRig rig("status@1.2:55");
  RunningEmulator& emu = rig.emu;
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 3.0);
  CHECK(rec.faults(DriverFault::kErrorStatus) >= 1);
  CHECK(rec.streaming_events() == 2);
  CHECK(d.streaming());
  CHECK(compare(rec, *emu).wrong == 0);
}

TEST_CASE("driver: TCP connection dropped - named as a reset, reconnected") {
  EmulatorConfig cfg = base_config();
  cfg.use_tcp = true;
  cfg.tcp_port = 0;
  cfg.faults = parse_faults("unplug@1.5:0.5");
  RunningEmulator emu(cfg);
  Recorder rec;
  HokuyoDriver d(std::make_unique<TcpTransport>("127.0.0.1", emu->tcp_port()), DriverConfig{}, rec);
  drive(d, 3.5);
  CHECK(rec.faults(DriverFault::kTcpReset) == 1);
  CHECK(rec.streaming_events() == 2);
  CHECK(d.streaming());
  CHECK(compare(rec, *emu).wrong == 0);
}

TEST_CASE("driver: a hung sensor - stall, timeouts, recovery once it answers again") {
  PtyRig rig("hang@1.2:1.5");
  Recorder& rec = rig.rec;
  HokuyoDriver& d = rig.driver;
  drive(d, 5.5);
  CHECK(rec.faults(DriverFault::kStreamStalled) == 1);
  CHECK(rec.faults(DriverFault::kTimeout) >= 1);
  CHECK(d.streaming());
  CHECK(rec.streaming_events() == 2);
}

TEST_CASE("driver: device missing at start - one fault, then it streams when it appears") {
  const TempDir dir;
  Recorder rec;
  HokuyoDriver d(std::make_unique<SerialTransport>(dir.link()), DriverConfig{}, rec);
  drive(d, 0.5);
  CHECK(rec.faults(DriverFault::kOpenFailed) == 1);
  CHECK_FALSE(d.streaming());
  EmulatorConfig cfg = base_config();
  cfg.pty_link = dir.link();
  RunningEmulator emu(cfg);
  const std::int64_t appeared = monotonic_ns();
  drive(d, 1.5);
  CHECK(d.streaming());
  REQUIRE(!rec.scans.empty());
  CHECK(rec.scans.front().received_ns - appeared < 1'000'000'000);
  CHECK(rec.faults(DriverFault::kOpenFailed) == 1);
}

TEST_CASE("driver: a second program cannot open the same tty") {
  const TempDir dir;
  EmulatorConfig cfg = base_config();
  cfg.pty_link = dir.link();
  RunningEmulator emu(cfg);
  SerialTransport a(dir.link()), b(dir.link());
  REQUIRE(a.open().status == IoStatus::kOk);
  const IoResult r = b.open();
  CHECK(r.status == IoStatus::kBusy);
}

TEST_CASE("driver: no heap allocation per scan while streaming") {
  struct Counting : DriverListener {
    long scans = 0;
    std::uint64_t last_sum = 0;
    void on_scan(const Scan& s) override {
      ++scans;
      last_sum = s.range_mm[540];
    }
  } counting;
  const TempDir dir;
  EmulatorConfig cfg = base_config();
  cfg.pty_link = dir.link();
  cfg.faults = parse_faults("corrupt=2e-5");  // rejections and resyncs on the way too
  RunningEmulator emu(cfg);
  HokuyoDriver d(std::make_unique<SerialTransport>(dir.link()), DriverConfig{}, counting);
  drive(d, 1.0);
  REQUIRE(d.streaming());
  const long scans_before = counting.scans;
  const long before = t_allocations;
  drive(d, 2.0);
  const long allocations = t_allocations - before;
  CHECK(counting.scans - scans_before >= 50);
  CHECK(allocations == 0);
  // The counter does count.
  const long b = t_allocations;
  ::operator delete(::operator new(16));  // a direct call, which cannot be elided
  CHECK(t_allocations == b + 1);
}

TEST_CASE("emulator: navigation goes out as MAVLink v2 over UDP at the scenario's rate") {
  const int sock = ::socket(AF_INET, SOCK_DGRAM, 0);
  REQUIRE(sock >= 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  socklen_t len = sizeof addr;
  ::getsockname(sock, reinterpret_cast<sockaddr*>(&addr), &len);
  const TempDir dir;
  EmulatorConfig cfg = base_config();
  cfg.pty_link = dir.link();
  cfg.nav_udp = "127.0.0.1:" + std::to_string(ntohs(addr.sin_port));
  long heartbeats = 0, attitudes = 0, positions = 0, other = 0;
  {
    RunningEmulator emu(cfg);
    const std::int64_t end = monotonic_ns() + 1'000'000'000;
    while (monotonic_ns() < end) {
      pollfd p{sock, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      unsigned char buf[300];
      const ssize_t n = ::recv(sock, buf, sizeof buf, 0);
      // MAVLink v2: 0xFD, len, incompat, compat, seq, sysid, compid, msgid (3 bytes LE).
      if (n < 12 || buf[0] != 0xFD || buf[5] != 1 || buf[6] != 1) {
        ++other;
        continue;
      }
      const unsigned msgid = buf[7] | (buf[8] << 8) | (buf[9] << 16);
      if (msgid == 0) ++heartbeats;
      else if (msgid == 30) ++attitudes;
      else if (msgid == 32) ++positions;
      else ++other;
    }
  }
  ::close(sock);
  INFO("heartbeats " << heartbeats << " attitude " << attitudes << " position " << positions);
  CHECK(heartbeats >= 1);
  CHECK(attitudes >= 40);  // 50 Hz in imav2010.toml, 1 s, generous
  CHECK(attitudes <= 55);
  CHECK(positions == Approx(attitudes).margin(1));
  CHECK(other == 0);
}
