// Zero heap allocations per scan and per datagram once warm, for the pipeline,
// the SCIP parser, the MAVLink navigation decoder and the whole onboard chain.
//
// This binary replaces the global operator new/delete (every form) and, outside
// sanitizer builds, interposes malloc/calloc/realloc/aligned allocations in
// front of glibc's (__libc_*), so an allocation from any library (libstdc++,
// toml++, Eigen) is counted too. Counting is switched on only around the
// measured calls. The inputs are a simulated flight over the IMAV 2010 field
// with its clutter (scenarios/imav2010-clutter.toml), lengthened to 35 s with a
// second copy of the field 100 m further on, so the counted scans see gates,
// flags, wires and bumps, and boxes both created and retired.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <string_view>
#include <vector>

#include <catch2/catch.hpp>

#include "slant/onboard_chain.hpp"
#include "slant/hokuyo/encoder.hpp"
#include "slant/hokuyo/parser.hpp"
#include "slant/mavlink/nav_decoder.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/nav.hpp"
#include "slant/pipeline.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/simulator.hpp"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SLANT_ALLOC_COUNT_MALLOC 0  // the sanitizer owns malloc; count operator new only
#else
#define SLANT_ALLOC_COUNT_MALLOC 1
#endif

namespace {
std::atomic<bool> g_counting{false};
// SLANT_ALLOC_ABORT=1 aborts at the first counted allocation: run under gdb
// for the backtrace of whoever allocated.
std::atomic<bool> g_abort_on_count{false};
std::atomic<std::size_t> g_news{0};     // operator new / new[] calls
std::atomic<std::size_t> g_mallocs{0};  // malloc-family calls (operator new's own included)

void note_counted() {
  if (g_abort_on_count.load(std::memory_order_relaxed)) std::abort();
}

void* counted_new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_news.fetch_add(1, std::memory_order_relaxed);
    note_counted();
  }
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* counted_new_aligned(std::size_t n, std::align_val_t al) {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_news.fetch_add(1, std::memory_order_relaxed);
    note_counted();
  }
  const auto a = static_cast<std::size_t>(al);
  if (void* p = std::aligned_alloc(a, (n + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
}  // namespace

// GCC pairs an inlined std::free with the replaced operator new and warns about
// a mismatch that is none: these operators are malloc and free.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t al) { return counted_new_aligned(n, al); }
void* operator new[](std::size_t n, std::align_val_t al) { return counted_new_aligned(n, al); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

#if SLANT_ALLOC_COUNT_MALLOC
// glibc's allocator under its internal names; these definitions take the place
// of malloc & co for the whole process (the executable comes first in symbol
// lookup), shared libraries included.
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t n);
void* __libc_memalign(std::size_t alignment, std::size_t n);
void __libc_free(void* p);

static void count_malloc() {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_mallocs.fetch_add(1, std::memory_order_relaxed);
    note_counted();
  }
}
void* malloc(std::size_t n) noexcept {
  count_malloc();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  count_malloc();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) noexcept {
  count_malloc();
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) noexcept {
  count_malloc();
  return __libc_memalign(alignment, n);
}
void* memalign(std::size_t alignment, std::size_t n) noexcept {
  count_malloc();
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) noexcept {
  count_malloc();
  void* p = __libc_memalign(alignment, n);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
void free(void* p) noexcept { __libc_free(p); }
}
#endif

namespace {

constexpr int kWarm = 300;      // scans or datagrams before counting
constexpr int kCounted = 1000;  // scans or datagrams counted

// Counts allocations from construction to stop(); nothing is counted outside.
class AllocationWindow {
 public:
  AllocationWindow() : news_(g_news.load()), mallocs_(g_mallocs.load()) {
    g_abort_on_count = std::getenv("SLANT_ALLOC_ABORT") != nullptr;
    g_counting = true;
  }
  ~AllocationWindow() { g_counting = false; }
  void stop() {
    g_counting = false;
    news = g_news.load() - news_;
    mallocs = g_mallocs.load() - mallocs_;
  }
  std::size_t news = 0, mallocs = 0;

 private:
  std::size_t news_, mallocs_;
};

slant::sim::Scenario flight_scenario() {
  slant::sim::Scenario s =
      slant::sim::load_scenario(SLANT_SOURCE_DIR "/scenarios/imav2010-clutter.toml");
  s.flight.waypoints = {{-40.0, 0.0, -3.0}, {135.0, 0.0, -3.0}};  // 35 s: 1400 scans
  const std::vector<slant::sim::ObjectSpec> field = s.objects;
  for (slant::sim::ObjectSpec o : field) {
    o.center[0] += 100.0;
    o.from[0] += 100.0;
    o.to[0] += 100.0;
    s.objects.push_back(o);
  }
  slant::sim::validate_scenario(s);
  return s;
}

slant::Config chain_config(const slant::sim::Scenario& s) {
  slant::Config c;
  c.pipeline.mount.kappa_rad = s.mount.kappa_deg * 3.14159265358979323846 / 180.0;
  return c;
}

// The flight as the pipeline sees it (decoded scans in true time, navigation
// samples) and as the links carry it (SCIP replies, MAVLink datagrams).
struct Flight {
  struct Event {
    bool scan;
    std::size_t index;
  };
  struct Nav {
    slant::AttitudeSample attitude;
    slant::PositionSample position;
  };
  struct Bytes {
    std::int64_t t_ns;
    std::vector<std::uint8_t> data;
  };
  std::vector<slant::Scan> scans;
  std::vector<Nav> navs;
  std::vector<Bytes> scan_replies;
  std::vector<Bytes> nav_datagrams;
  std::vector<Event> order;
};

const Flight& flight() {
  static const Flight f = [] {
    Flight out;
    const slant::sim::Scenario s = flight_scenario();
    slant::sim::Simulator sim(s);
    auto sim_scan = std::make_unique<slant::sim::SimScan>();
    slant::sim::SimNav nav{};
    slant::sim::Simulator::Event kind{};
    slant::mavlink::Sender sender(1, 1);
    std::array<char, 64> echo_buf{};
    const std::string_view echo =
        slant::hokuyo::scan_echo("MD0000108001000", 0, echo_buf.data(), echo_buf.size());
    std::vector<char> buf(16384);
    while (sim.next(kind, *sim_scan, nav)) {
      if (kind == slant::sim::Simulator::Event::kScan) {
        slant::Scan scan;
        scan.first_step = 0;
        scan.last_step = 1080;
        scan.count = 1081;
        scan.t_step0_ns = sim_scan->t_step0_ns;
        scan.sensor_time_ms = sim_scan->sensor_time_ms;
        scan.range_mm = sim_scan->range_mm;
        out.order.push_back({true, out.scans.size()});
        out.scans.push_back(scan);
        const std::size_t n = slant::hokuyo::encode_scan_reply(
            echo, "99", sim_scan->sensor_time_ms, sim_scan->range_mm.data(), 1081, 3, nullptr,
            buf.data(), buf.size());
        REQUIRE(n > 0);
        out.scan_replies.push_back({sim_scan->t_last_byte_ns, {buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n)}});
      } else {
        const std::int64_t t_valid_ns = std::int64_t{nav.time_boot_ms} * 1'000'000;
        Flight::Nav sample;
        sample.attitude.t_ns = t_valid_ns;
        sample.attitude.q_ned_body =
            slant::quaternion_from_euler(nav.roll_rad, nav.pitch_rad, nav.yaw_rad);
        sample.position.t_ns = t_valid_ns;
        sample.position.p_ned = nav.p_ned;
        sample.position.v_ned = nav.v_ned;
        out.order.push_back({false, out.navs.size()});
        out.navs.push_back(sample);
        auto* p = reinterpret_cast<std::uint8_t*>(buf.data());
        std::size_t n = sender.encode_attitude(p, buf.size(), nav.time_boot_ms,
                                               static_cast<float>(nav.roll_rad),
                                               static_cast<float>(nav.pitch_rad),
                                               static_cast<float>(nav.yaw_rad));
        n += sender.encode_local_position_ned(
            p + n, buf.size() - n, nav.time_boot_ms, static_cast<float>(nav.p_ned.x()),
            static_cast<float>(nav.p_ned.y()), static_cast<float>(nav.p_ned.z()),
            static_cast<float>(nav.v_ned.x()), static_cast<float>(nav.v_ned.y()),
            static_cast<float>(nav.v_ned.z()));
        REQUIRE(n > 0);
        out.nav_datagrams.push_back({nav.t_arrival_ns, {p, p + n}});
      }
    }
    return out;
  }();
  return f;
}

class CountingListener : public slant::hokuyo::ScipListener {
 public:
  void on_scan(const slant::Scan& scan, const slant::hokuyo::ScipReplyInfo&) override {
    ++scans;
    last_count = scan.count;
  }
  void on_reply(const slant::hokuyo::ScipReplyInfo&, const slant::hokuyo::ScipReplyLines&) override {
    ++replies;
  }
  void on_error(const slant::hokuyo::ScipError& e) override {
    if (e.rejected) ++rejected;
  }
  int scans = 0, replies = 0, rejected = 0, last_count = 0;
};

}  // namespace

TEST_CASE("alloc: the counters see operator new and malloc") {
  static void* volatile sink = nullptr;
  AllocationWindow w;
  sink = ::operator new(24);
  ::operator delete(sink);
  sink = std::malloc(24);
  std::free(sink);
  w.stop();
  CHECK(w.news == 1);
#if SLANT_ALLOC_COUNT_MALLOC
  CHECK(w.mallocs == 2);  // operator new's own malloc and the direct one
#endif
}

TEST_CASE("alloc: Pipeline::process allocates nothing over 1000 scans once warm") {
  const Flight& f = flight();
  REQUIRE(f.scans.size() >= kWarm + kCounted);
  const slant::Config config = chain_config(flight_scenario());
  auto pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
  auto nav = std::make_unique<slant::NavBuffer>();
  int scans = 0, with_points = 0, gates = 0;
  std::unique_ptr<AllocationWindow> window;
  for (const Flight::Event& e : f.order) {
    if (!e.scan) {
      nav->add(f.navs[e.index].attitude);
      nav->add(f.navs[e.index].position);
      continue;
    }
    if (scans == kWarm) window = std::make_unique<AllocationWindow>();
    const slant::ScanResult& r = pipeline->process(f.scans[e.index], *nav);
    if (++scans == kWarm + kCounted) {
      window->stop();
      break;
    }
    if (scans > kWarm) {
      with_points += r.obstacle_points > 0 ? 1 : 0;
      gates += r.gate.found ? 1 : 0;
    }
  }
  REQUIRE(window);
  // The counted scans did real work: obstacles in view, the gate found.
  CHECK(with_points > 100);
  CHECK(gates > 10);
  CHECK(window->news == 0);
  CHECK(window->mallocs == 0);
}

TEST_CASE("alloc: ScipParser::feed allocates nothing over 1000 scans, split and damaged ones too") {
  const Flight& f = flight();
  REQUIRE(f.scan_replies.size() >= kWarm + kCounted);
  CountingListener listener;
  auto parser = std::make_unique<slant::hokuyo::ScipParser>(listener);
  std::vector<char> damaged(16384);  // sized before counting
  std::unique_ptr<AllocationWindow> window;
  int expected_rejected = 0;
  for (int i = 0; i < kWarm + kCounted; ++i) {
    const std::vector<std::uint8_t>& reply = f.scan_replies[static_cast<std::size_t>(i)].data;
    const auto* bytes = reinterpret_cast<const char*>(reply.data());
    if (i == kWarm) window = std::make_unique<AllocationWindow>();
    if (i % 50 == 7) {
      // One scan in 50 with a flipped data byte: its block sum fails, it is rejected.
      std::copy(bytes, bytes + reply.size(), damaged.begin());
      damaged[reply.size() / 2] = static_cast<char>(damaged[reply.size() / 2] ^ 0x01);
      parser->feed(damaged.data(), reply.size());
      ++expected_rejected;
    } else if (i % 3 == 0) {
      // Split at odd places, as a USB read would.
      for (std::size_t at = 0; at < reply.size(); at += 509) {
        parser->feed(bytes + at, std::min<std::size_t>(509, reply.size() - at));
      }
    } else {
      parser->feed(bytes, reply.size());
    }
  }
  if (window) window->stop();  // before any assertion: reporting one may allocate
  REQUIRE(window);
  CHECK(listener.rejected == expected_rejected);
  CHECK(listener.scans == kWarm + kCounted - expected_rejected);
  CHECK(listener.last_count == 1081);
  CHECK(window->news == 0);
  CHECK(window->mallocs == 0);
}

TEST_CASE("alloc: NavDecoder::feed allocates nothing over 1000 datagrams, garbage too") {
  const Flight& f = flight();
  REQUIRE(f.nav_datagrams.size() >= kWarm + kCounted);
  slant::mavlink::NavDecoder decoder;
  slant::mavlink::NavBatch batch;
  std::vector<std::uint8_t> bad(64);
  for (std::size_t i = 0; i < bad.size(); ++i) bad[i] = static_cast<std::uint8_t>(i * 37 + 11);
  std::unique_ptr<AllocationWindow> window;
  int samples = 0;
  for (int i = 0; i < kWarm + kCounted; ++i) {
    if (i == kWarm) window = std::make_unique<AllocationWindow>();
    const auto& d = f.nav_datagrams[static_cast<std::size_t>(i)];
    const int n = decoder.feed(d.data.data(), d.data.size(), d.t_ns, batch);
    if (i >= kWarm) samples += n;
    if (i % 20 == 0) decoder.feed(bad.data(), bad.size(), d.t_ns, batch);  // not MAVLink
  }
  if (window) window->stop();  // before any assertion: reporting one may allocate
  REQUIRE(window);
  CHECK(samples == 2 * kCounted);  // one attitude and one position per datagram
  CHECK(decoder.counters().drops(slant::mavlink::NavDrop::kNotMavlink) ==
        static_cast<std::uint64_t>((kWarm + kCounted + 19) / 20));
  CHECK(window->news == 0);
  CHECK(window->mallocs == 0);
}

TEST_CASE("alloc: OnboardChain allocates nothing over 1000 scans and their navigation once warm") {
  const Flight& f = flight();
  const slant::Config config = chain_config(flight_scenario());
  int results = 0, valid_heights = 0;
  auto chain = std::make_unique<slant::OnboardChain>(
      config, [&](const slant::ScanResult& r, const slant::Scan&, std::int64_t) {
        ++results;
        valid_heights += r.height.valid() ? 1 : 0;
      });
  std::size_t next_nav = 0;
  std::unique_ptr<AllocationWindow> window;
  for (int i = 0; i < kWarm + kCounted; ++i) {
    const auto& reply = f.scan_replies[static_cast<std::size_t>(i)];
    // The navigation that arrived before this scan's last byte, then the scan.
    while (next_nav < f.nav_datagrams.size() && f.nav_datagrams[next_nav].t_ns <= reply.t_ns) {
      const auto& d = f.nav_datagrams[next_nav++];
      chain->nav_datagram(d.data.data(), d.data.size(), d.t_ns);
    }
    if (i == kWarm) window = std::make_unique<AllocationWindow>();
    chain->scanner_bytes(reply.data.data(), reply.data.size(), reply.t_ns);
  }
  if (window) window->stop();  // before any assertion: reporting one may allocate
  REQUIRE(window);
  CHECK(results == kWarm + kCounted);
  CHECK(chain->counters().scans_without_nav <= 1);
  // Real work, not an accuracy test: most scans give a valid height.
  INFO("valid heights: " << valid_heights << " of " << results);
  CHECK(valid_heights > kCounted);
  CHECK(window->news == 0);
  CHECK(window->mallocs == 0);
}
