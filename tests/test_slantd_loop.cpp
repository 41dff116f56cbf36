// slantd's loop in-process against the emulator (a real pseudo-terminal and
// real loopback UDP): once warm, the loop thread allocates nothing; the
// recording it makes replays through the same chain.
// This binary replaces the global operator new to count, per thread.
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>
#include <thread>

#include "daemon.hpp"
#include "slant/onboard_chain.hpp"
#include "slant/emulator/emulator.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/slog/reader.hpp"

namespace {
thread_local bool t_counting = false;
thread_local std::uint64_t t_allocations = 0;

void* counted_alloc(std::size_t n) {
  if (t_counting) ++t_allocations;
  void* p = std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
void* counted_aligned_alloc(std::size_t n, std::size_t align) {
  if (t_counting) ++t_allocations;
  void* p = std::aligned_alloc(align, (n + align - 1) / align * align);
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  return counted_aligned_alloc(n, static_cast<std::size_t>(a));
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return counted_aligned_alloc(n, static_cast<std::size_t>(a));
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

using namespace slant;

TEST_CASE("loop: no allocation on the loop thread once warm, the recording replays") {
  char dir_template[] = "/tmp/test_slantd_loop-XXXXXX";
  REQUIRE(::mkdtemp(dir_template) != nullptr);
  const std::string dir = dir_template;
  const std::string link = dir + "/utm";
  const std::string record = dir + "/run.slog";

  daemon::DaemonOptions options;
  options.config.links.nav_udp = "127.0.0.1:0";
  options.config.links.out_udp = "127.0.0.1:9";  // discard: nobody listens, nothing blocks
  options.record_path = record;
  options.duration_s = 8.0;
  options.print_status = false;
  daemon::Daemon d(options);

  emulator::EmulatorConfig ec;
  ec.scenario = sim::load_scenario(std::string(SLANT_SOURCE_DIR) + "/scenarios/imav2010.toml");
  ec.pty_link = link;
  ec.nav_udp = "127.0.0.1:" + std::to_string(d.nav_port());
  emulator::Emulator emu(ec);
  std::atomic<bool> stop_emulator{false};
  std::thread emulator_thread([&] { emu.run(stop_emulator); });

  d.set_scanner(std::make_unique<hokuyo::SerialTransport>(link));
  std::uint64_t counted_cycles = 0;
  // From 3 s on (the scanner streams, navigation flows, the boxes and the gate come
  // at ~5.6 s) everything the loop thread does is counted, waits included.
  d.set_cycle_hook([&](std::uint64_t cycle) {
    if (cycle == daemon::Daemon::kLoopEnded) {
      t_counting = false;
      return;
    }
    if (cycle == 120) t_counting = true;
    if (t_counting) ++counted_cycles;
  });
  const std::atomic<bool> stop{false};
  const int rc = d.run(stop);
  t_counting = false;
  stop_emulator = true;
  emulator_thread.join();

  CHECK(rc == 0);
  INFO(d.summary());
  CHECK(t_allocations == 0);
  CHECK(counted_cycles >= 150);
  const daemon::Status& s = d.status();
  CHECK(s.scans_processed >= 280);
  CHECK(s.distance_sensor_sent >= 150);
  CHECK(s.boxes >= 2);
  CHECK(s.gate_state != mavlink::GateState::kNone);
  CHECK(s.drops.total() == 0);

  // The recording: everything that crossed the links, in order, replayable.
  slog::Reader reader;
  REQUIRE(reader.open(record).ok);
  CHECK(std::string(reader.meta()).find("model = \"UTM-30LX\"") != std::string::npos);
  Config replay_config;
  apply_recording_meta(reader.meta(), record, replay_config.pipeline.mount);
  std::uint64_t out_records = 0, nav_records = 0, events = 0;
  std::int64_t last_t = INT64_MIN;
  bool ordered = true;
  OnboardChain chain(replay_config, nullptr);
  slog::Record r;
  while (reader.next(r)) {
    ordered = ordered && r.t_ns >= last_t;  // channels interleave as they happened
    last_t = r.t_ns;
    switch (r.channel) {
      case slog::Channel::kScannerRx:
        chain.scanner_bytes(r.payload.data(), r.payload.size(), r.t_ns);
        break;
      case slog::Channel::kNavRx:
        ++nav_records;
        chain.nav_datagram(r.payload.data(), r.payload.size(), r.t_ns);
        break;
      case slog::Channel::kOutTx: ++out_records; break;
      case slog::Channel::kEvent: ++events; break;
      default: break;
    }
  }
  CHECK(ordered);
  CHECK(reader.counters().damaged_regions == 0);
  CHECK(nav_records == s.nav_datagrams);
  CHECK(out_records == s.out_messages);
  CHECK(events >= 3);  // started, scanner streaming, stopped
  // The replay sees every scan the daemon processed (as slant-replay would).
  CHECK(chain.counters().scans_processed >= s.scans_processed);
  CHECK(chain.counters().scans_processed <= s.scans_processed + 2);
  CHECK(s.record_drops == 0);
  std::remove(record.c_str());
  ::rmdir(dir.c_str());
}
