// libFuzzer: the SCIP driver's state machine (HokuyoDriver), not only its
// parser. The driver talks through its own Transport interface; here that is
// an in-memory link whose received bytes, failures and clock come from the
// input, one operation at a time:
//
//   byte 0      driver options: bit 0 intensity (ME), bit 1 no clock sync,
//               bit 2 timestamp at the rear, bit 3 a short step range
//   then ops    op byte (mod 8), argument byte; the driver is polled after each:
//     0..3      raw: the next (arg + 1) input bytes arrive as one read
//     4         the sensor's correct answer to the last command the driver
//               sent (project encoder), status from arg (mostly the good one)
//     5         one streamed scan for the running request; arg >= 128 flips one
//               byte of it (a bad sum, a torn line)
//     6         time passes: arg * 5 ms (reply timeout, stall, reopen backoff)
//     7         a link event: the next read hangs up / resets / fails, the next
//               write fails, the next open fails or is still in progress
//
// At most kMaxBytesPerInput arrive per input (about 28 full scans): beyond
// that an input only repeats what shorter ones do, at a cost per execution that
// grew with the corpus (a 1000-byte input streamed over a megabyte).
//
// Checks: a scan comes out only while streaming, stamped, within its buffer;
// counters agree with what the listener saw; every event is one terminated
// line; no heap allocation inside poll() while streaming (the per-scan path).
#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string_view>

#include <sanitizer/allocator_interface.h>

#include "slant/hokuyo/driver.hpp"
#include "slant/hokuyo/encoder.hpp"
#include "slant/hokuyo/encoding.hpp"

namespace {

// Every heap block allocated (malloc, new), seen through the sanitizer's hook.
long g_allocations = 0;
constexpr std::size_t kMaxBytesPerInput = 96 * 1024;
void count_malloc(const volatile void*, std::size_t) { ++g_allocations; }

// The driver stamps with a plain function: a counter that moves 1 ms per
// reading, so the clock-sync loop (which waits until a time has passed) ends.
std::int64_t g_now_ns = 0;
std::int64_t fake_clock() { return g_now_ns += 1'000'000; }

using slant::hokuyo::IoResult;
using slant::hokuyo::IoStatus;

// An always-readable descriptor for fd(): the driver poll()s it while it waits
// for a reply; /dev/null answers at once, so no input ever sleeps.
int ready_fd() {
  static const int fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  return fd;
}

class MemoryTransport final : public slant::hokuyo::Transport {
 public:
  IoResult open() override {
    if (fail_open_) {
      fail_open_ = false;
      return {IoStatus::kNotPresent, 0, ENOENT};
    }
    if (connect_pending_) {
      connect_pending_ = false;
      connecting_ = true;
      return {IoStatus::kInProgress, 0, 0};
    }
    open_ = true;
    rx_len_ = rx_at_ = 0;
    return {};
  }
  IoResult finish_open() override {
    if (!connecting_) return {IoStatus::kError, 0, EINVAL};
    connecting_ = false;
    open_ = true;
    rx_len_ = rx_at_ = 0;
    return {};
  }
  void close() override { open_ = connecting_ = false; }
  bool is_open() const override { return open_; }
  IoResult read(char* buf, std::size_t cap) override {
    if (!open_) return {IoStatus::kError, 0, EBADF};
    if (read_error_ != IoStatus::kOk) {
      const IoStatus s = read_error_;
      read_error_ = IoStatus::kOk;
      return {s, 0, s == IoStatus::kError ? EIO : 0};
    }
    if (rx_at_ == rx_len_) return {IoStatus::kWouldBlock, 0, 0};
    const std::size_t n = std::min(cap, rx_len_ - rx_at_);
    std::memcpy(buf, rx_.data() + rx_at_, n);
    rx_at_ += n;
    return {IoStatus::kOk, n, 0};
  }
  IoResult write(const char* data, std::size_t n) override {
    if (!open_) return {IoStatus::kError, 0, EBADF};
    if (fail_write_) {
      fail_write_ = false;
      return {IoStatus::kUnplugged, 0, EIO};
    }
    for (std::size_t i = 0; i < n; ++i) {
      if (data[i] == '\n') {
        std::memcpy(last_.data(), line_.data(), line_len_);
        last_len_ = line_len_;
        line_len_ = 0;
      } else if (line_len_ < line_.size()) {
        line_[line_len_++] = data[i];
      }
    }
    return {IoStatus::kOk, n, 0};
  }
  int fd() const override { return open_ ? ready_fd() : -1; }
  const std::string& name() const override { return name_; }

  // What the sensor side sends next.
  void arrive(const char* data, std::size_t n) {
    if (!open_) return;  // nobody listening: the bytes are lost, as on a dead link
    if (rx_at_ == rx_len_) rx_at_ = rx_len_ = 0;
    n = std::min(n, rx_.size() - rx_len_);
    std::memcpy(rx_.data() + rx_len_, data, n);
    rx_len_ += n;
  }
  std::string_view last_command() const { return {last_.data(), last_len_}; }
  void reset() {
    open_ = connecting_ = fail_write_ = fail_open_ = connect_pending_ = false;
    read_error_ = IoStatus::kOk;
    rx_len_ = rx_at_ = line_len_ = last_len_ = 0;
  }

  IoStatus read_error_ = IoStatus::kOk;
  bool fail_write_ = false;
  bool fail_open_ = false;
  bool connect_pending_ = false;

 private:
  std::string name_ = "memory link";
  bool open_ = false;
  bool connecting_ = false;
  std::array<char, 1 << 16> rx_;  // holds only what arrive() put there
  std::size_t rx_len_ = 0, rx_at_ = 0;
  std::array<char, 40> line_{}, last_{};
  std::size_t line_len_ = 0, last_len_ = 0;
};

// What the driver owns: a handle on the one MemoryTransport, which lives for
// the whole run (a fresh 64 KiB buffer per input cost page faults and a
// memset on every execution).
class LinkHandle final : public slant::hokuyo::Transport {
 public:
  explicit LinkHandle(MemoryTransport& link) : link_(link) {}
  IoResult open() override { return link_.open(); }
  IoResult finish_open() override { return link_.finish_open(); }
  void close() override { link_.close(); }
  bool is_open() const override { return link_.is_open(); }
  IoResult read(char* buf, std::size_t cap) override { return link_.read(buf, cap); }
  IoResult write(const char* data, std::size_t n) override { return link_.write(data, n); }
  int fd() const override { return link_.fd(); }
  const std::string& name() const override { return link_.name(); }

 private:
  MemoryTransport& link_;
};

class CheckingListener final : public slant::hokuyo::DriverListener {
 public:
  explicit CheckingListener(const slant::hokuyo::HokuyoDriver*& driver) : driver_(driver) {}
  void on_scan(const slant::Scan& scan) override {
    if (driver_ == nullptr || !driver_->streaming()) std::abort();
    if (scan.count < 0 || scan.count > slant::kMaxSteps) std::abort();
    if (scan.step_period_ns <= 0) std::abort();
    ++scans;
  }
  void on_event(const slant::hokuyo::DriverEvent& e) override {
    const std::size_t len = ::strnlen(e.text, sizeof e.text);
    if (len == 0 || len == sizeof e.text) std::abort();
    if (e.kind == slant::hokuyo::DriverEvent::Kind::kFault) ++faults;
  }
  std::uint64_t scans = 0;
  std::uint64_t faults = 0;

 private:
  const slant::hokuyo::HokuyoDriver*& driver_;
};

// Step range and cluster of an "MDsssseeeecc..." request.
bool request_steps(std::string_view req, int& first, int& last, int& cluster) {
  if (req.size() < 15) return false;
  auto num = [&](std::size_t at, std::size_t n, int& v) {
    v = 0;
    for (std::size_t i = at; i < at + n; ++i) {
      if (req[i] < '0' || req[i] > '9') return false;
      v = v * 10 + (req[i] - '0');
    }
    return true;
  };
  return num(2, 4, first) && num(6, 4, last) && num(10, 2, cluster) && first <= last &&
         last < slant::kMaxSteps;
}

struct Sensor {
  std::array<std::uint32_t, slant::kMaxSteps> ranges{};
  std::array<std::uint32_t, slant::kMaxSteps> intensity{};
  std::array<char, 16384> buf{};
  slant::hokuyo::VersionInfo version;
  slant::hokuyo::SensorParameters params;
  slant::hokuyo::SensorState state;
  Sensor() {
    for (std::size_t i = 0; i < ranges.size(); ++i) {
      ranges[i] = 800 + static_cast<std::uint32_t>((i * 37) % 29000);
      intensity[i] = 1000 + static_cast<std::uint32_t>(i % 3000);
    }
  }

  // Streamed scans, encoded once per echo and then only re-timed: encoding
  // 1081 steps per scan was most of the time per input, and it is the
  // harness's work, not the driver's.
  static constexpr std::size_t kEchoCapacity = 64;
  struct CachedScan {
    std::array<char, kEchoCapacity> echo{};
    std::size_t echo_len = 0;
    std::array<char, 8192> bytes{};
    std::size_t n = 0;
  };
  std::array<CachedScan, 8> cache{};
  std::size_t cache_next = 0;
  // The scan reply for `echo`, stamped sensor_ms; empty if it cannot be encoded.
  std::string_view scan(std::string_view echo, int first, int count, bool me,
                        std::uint32_t sensor_ms) {
    CachedScan* hit = nullptr;
    for (CachedScan& c : cache) {
      if (c.n > 0 && std::string_view(c.echo.data(), c.echo_len) == echo) hit = &c;
    }
    if (hit == nullptr) {
      if (echo.size() > kEchoCapacity) return {};
      hit = &cache[cache_next++ % cache.size()];
      std::memcpy(hit->echo.data(), echo.data(), echo.size());
      hit->echo_len = echo.size();
      hit->n = slant::hokuyo::encode_scan_reply(
          echo, "99", 0, ranges.data() + first, count, 3,
          me ? intensity.data() + first : nullptr, hit->bytes.data(), hit->bytes.size());
      if (hit->n == 0) return {};
    }
    // The time line follows "echo LF 99 sum LF": 4 chars and their sum.
    char* t = hit->bytes.data() + hit->echo_len + 1 + 4;
    slant::hokuyo::encode_chars(sensor_ms & 0xFFFFFFu, 4, t);
    t[4] = slant::hokuyo::sum_char(std::string_view(t, 4));
    return {hit->bytes.data(), hit->n};
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace slant::hokuyo;
  static Sensor sensor;  // built once: the replies' fixed parts
  static const int hooked = __sanitizer_install_malloc_and_free_hooks(&count_malloc, nullptr);
  (void)hooked;
  if (size == 0) return 0;
  const std::uint8_t options = data[0];
  DriverConfig cfg;
  cfg.intensity = (options & 1) != 0;
  cfg.sync_clock = (options & 2) == 0;
  cfg.timestamp_at_rear = (options & 4) != 0;
  if (options & 8) {
    cfg.first_step = 500;
    cfg.last_step = 580;
  }
  cfg.clock = &fake_clock;
  cfg.max_block_ns = 0;  // as the daemon runs it
  // Each clock-sync poll waits this long for its answer, 1 ms per clock reading
  // (fake_clock): 4 readings instead of the default 20, the same code path.
  cfg.sync_block_ns = 4'000'000;
  g_now_ns = 1'000'000'000;

  static MemoryTransport link;
  link.reset();
  auto owned = std::make_unique<LinkHandle>(link);
  const HokuyoDriver* watched = nullptr;
  CheckingListener listener(watched);
  HokuyoDriver driver(std::move(owned), cfg, listener);
  watched = &driver;

  std::uint32_t sensor_ms = 5000;
  int remaining = 0;
  std::size_t at = 1;
  auto next = [&]() -> std::uint8_t { return at < size ? data[at++] : 0; };
  driver.poll(g_now_ns);
  std::size_t fed = 0;  // bytes arrived so far (kMaxBytesPerInput)
  while (at < size && fed < kMaxBytesPerInput) {
    const std::uint8_t op = next() % 8;
    const std::uint8_t arg = next();
    char* out = sensor.buf.data();
    const std::size_t cap = sensor.buf.size();
    switch (op) {
      case 0: case 1: case 2: case 3: {
        const std::size_t n = std::min<std::size_t>(std::size_t{arg} + 1, size - at);
        link.arrive(reinterpret_cast<const char*>(data) + at, n);
        fed += n;
        at += n;
        break;
      }
      case 4: {
        const std::string_view cmd = link.last_command();
        static constexpr std::array<const char*, 8> kOther = {"0E", "01", "02", "10",
                                                              "50", "99", "0L", "  "};
        const bool good = arg < 160;
        const std::string_view status = good ? "00" : kOther[arg % kOther.size()];
        std::size_t n = 0;
        if (!good || cmd.size() < 2) {
          n = encode_reply(cmd, status, nullptr, 0, out, cap);
        } else if (cmd == "VV") {
          n = encode_vv_reply(cmd, sensor.version, out, cap);
        } else if (cmd == "PP") {
          n = encode_pp_reply(cmd, sensor.params, out, cap);
        } else if (cmd == "II") {
          sensor.state.time_ms = sensor_ms;
          n = encode_ii_reply(cmd, sensor.state, out, cap);
        } else if (cmd == "TM1") {
          n = encode_tm1_reply(cmd, sensor_ms, out, cap);
        } else {
          if (cmd[0] == 'M') remaining = 0;
          n = encode_reply(cmd, status, nullptr, 0, out, cap);
        }
        link.arrive(out, n);
        fed += n;
        break;
      }
      case 5: {
        const std::string_view req = link.last_command();
        int first = 0, last = 0, cluster = 1;
        if (!request_steps(req, first, last, cluster)) break;
        if (cluster < 1) cluster = 1;
        const int count = (last - first) / cluster + 1;
        std::array<char, 64> echo{};
        const std::string_view e = scan_echo(req, remaining, echo.data(), echo.size());
        if (e.empty()) break;
        sensor_ms = (sensor_ms + 25) & 0xFFFFFF;
        g_now_ns += 25'000'000;
        const std::string_view scan = sensor.scan(e, first, count, req[1] == 'E', sensor_ms);
        if (scan.empty() || scan.size() > cap) break;
        std::memcpy(out, scan.data(), scan.size());
        if (arg >= 128) out[(std::size_t{arg} * 131 + at) % scan.size()] ^= 0x20;
        link.arrive(out, scan.size());
        fed += scan.size();
        break;
      }
      case 6:
        g_now_ns += std::int64_t{arg} * 5'000'000;
        sensor_ms = (sensor_ms + arg * 5u) & 0xFFFFFF;
        break;
      default:
        switch (arg % 6) {
          case 0: link.read_error_ = IoStatus::kUnplugged; break;
          case 1: link.read_error_ = IoStatus::kReset; break;
          case 2: link.read_error_ = IoStatus::kError; break;
          case 3: link.fail_write_ = true; break;
          case 4: link.fail_open_ = true; break;
          default: link.connect_pending_ = true; break;
        }
        break;
    }
    const bool was_streaming = driver.streaming();
    const long allocations = g_allocations;
    driver.poll(g_now_ns);
    if (was_streaming && driver.streaming() && g_allocations != allocations) std::abort();
  }
  const DriverStats& st = driver.stats();
  std::uint64_t faults = 0;
  for (std::uint64_t f : st.faults) faults += f;
  if (st.scans_delivered != listener.scans || faults != listener.faults) std::abort();
  if (driver.parser_counters().scans_ok < st.scans_delivered) std::abort();
  static const bool trace = std::getenv("FUZZ_SCIP_DRIVER_TRACE") != nullptr;
  if (trace) {  // to see where a seed takes the driver
    std::fprintf(stderr, "state '%s', %llu scans, %llu faults, %llu restarts, %llu opens\n",
                 state_name(driver.state()), static_cast<unsigned long long>(st.scans_delivered),
                 static_cast<unsigned long long>(faults),
                 static_cast<unsigned long long>(st.restarts),
                 static_cast<unsigned long long>(st.opens));
  }
  return 0;
}
