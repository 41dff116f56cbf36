// slant-bench-callgrind: the work whose instructions bench/callgrind.sh counts.
//   slant-bench-callgrind pipeline|scip|replay [ROUNDS]
//   slant-bench-callgrind flatcost [MINUTES]
// Flies imav2010-clutter in memory (set-up, not counted: callgrind collects only
// inside the function named by --toggle-collect), then runs ROUNDS passes over
// its 480 scans through the Pipeline, the ScipParser or the whole OnboardChain,
// and prints how many scans went through, for the per-scan division.
// flatcost flies the long straight flight of BM_FlatCost (MINUTES, 30) and
// counts Pipeline::process() in its first and its last minute only, through
// callgrind's client requests (run with --instr-atstart=no --collect-atstart=no:
// the 28 minutes between run uninstrumented, at a fraction of the cost); it
// dumps one profile per minute, "first-minute" and "last-minute".
// patrol replays bench/patrol.toml (seven laps over the same gate) through the
// whole OnboardChain, counted by client requests around each chain call (run
// with --instr-atstart=no --collect-atstart=no), and dumps one profile per lap,
// "lap-1" .. "lap-7"; it prints "lap K SCANS" per lap.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "flight.hpp"
#include "slant/onboard_chain.hpp"
#include "slant/hokuyo/parser.hpp"
#include "slant/pipeline.hpp"

// Debian's valgrind package has the header; the other modes need no client requests.
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define SLANT_HAVE_CALLGRIND_H 1
#endif

namespace {

class Sink : public slant::hokuyo::ScipListener {
 public:
  void on_scan(const slant::Scan&, const slant::hokuyo::ScipReplyInfo&) override { ++scans; }
  void on_reply(const slant::hokuyo::ScipReplyInfo&, const slant::hokuyo::ScipReplyLines&) override {}
  void on_error(const slant::hokuyo::ScipError&) override { ++errors; }
  long scans = 0, errors = 0;
};

// The per-scan instructions of the first and the last minute of a long flight.
#ifdef SLANT_HAVE_CALLGRIND_H
int flat_cost(double minutes) {
  const slant::sim::Scenario s = slant::bench::long_clutter_scenario(minutes * 60.0);
  const slant::Config config = slant::bench::config_for(s);
  slant::bench::FlightStream stream(s);
  const std::int64_t total = stream.simulator().scan_count();
  const auto minute = static_cast<std::int64_t>(std::llround(60.0 * s.sensor.rate_hz));
  auto pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
  auto nav = std::make_unique<slant::NavBuffer>();
  CALLGRIND_START_INSTRUMENTATION;
  const std::int64_t scans =
      slant::bench::play(stream, *nav, [&](std::int64_t index, const slant::Scan& scan) {
        if (index == total - minute) CALLGRIND_START_INSTRUMENTATION;
        const bool counted = index < minute || index >= total - minute;
        if (counted) CALLGRIND_TOGGLE_COLLECT;
        pipeline->process(scan, *nav);
        if (counted) CALLGRIND_TOGGLE_COLLECT;
        if (index + 1 == minute) {
          CALLGRIND_DUMP_STATS_AT("first-minute");
          CALLGRIND_STOP_INSTRUMENTATION;
        }
      });
  CALLGRIND_DUMP_STATS_AT("last-minute");
  // Both counted stretches are one minute long (the flight is at least two).
  std::printf("scans %lld\nfirst %lld\nlast %lld\nboxes_created %lld\nboxes_retired %lld\n",
              static_cast<long long>(scans), static_cast<long long>(minute),
              static_cast<long long>(minute),
              static_cast<long long>(pipeline->boxes().boxes_created()),
              static_cast<long long>(pipeline->boxes().boxes_retired()));
  return 0;
}

// The whole chain over the patrol, one profile per lap.
int patrol() {
  const slant::sim::Scenario s = slant::bench::patrol_scenario();
  const slant::Config config = slant::bench::config_for(s);
  const slant::bench::Laps laps = slant::bench::laps_of(s);
  const slant::bench::WireFlight w = slant::bench::wire_flight(s);
  std::vector<long> lap_scans(static_cast<std::size_t>(laps.count), 0);
  slant::OnboardChain chain(config, {});
  int lap = 0;
  CALLGRIND_START_INSTRUMENTATION;
  for (const auto& r : w.records) {
    const int k = laps.lap_of(r.t_ns);
    if (k != lap) {
      char name[32];
      std::snprintf(name, sizeof name, "lap-%d", lap + 1);
      CALLGRIND_DUMP_STATS_AT(name);
      lap = k;
    }
    CALLGRIND_TOGGLE_COLLECT;
    if (r.channel == 1) {
      const std::uint64_t before = chain.counters().scans_processed;
      chain.scanner_bytes(w.bytes.data() + r.offset, r.size, r.t_ns);
      lap_scans[static_cast<std::size_t>(lap)] += static_cast<long>(chain.counters().scans_processed - before);
    } else {
      chain.nav_datagram(w.bytes.data() + r.offset, r.size, r.t_ns);
    }
    CALLGRIND_TOGGLE_COLLECT;
  }
  char name[32];
  std::snprintf(name, sizeof name, "lap-%d", lap + 1);
  CALLGRIND_DUMP_STATS_AT(name);
  std::printf("scans %llu\nboxes_created %llu\nboxes_merged %llu\nboxes_retired %llu\n",
              static_cast<unsigned long long>(chain.counters().scans_processed),
              static_cast<unsigned long long>(chain.pipeline().boxes().boxes_created()),
              static_cast<unsigned long long>(chain.pipeline().boxes().boxes_merged()),
              static_cast<unsigned long long>(chain.pipeline().boxes().boxes_retired()));
  for (std::size_t k = 0; k < lap_scans.size(); ++k) std::printf("lap %zu %ld\n", k + 1, lap_scans[k]);
  return 0;
}
#else
int patrol() {
  std::fprintf(stderr, "slant-bench-callgrind: built without valgrind/callgrind.h (Debian: valgrind)\n");
  return 1;
}
int flat_cost(double) {
  std::fprintf(stderr, "slant-bench-callgrind: built without valgrind/callgrind.h (Debian: valgrind)\n");
  return 1;
}
#endif

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr,
                 "usage: slant-bench-callgrind pipeline|scip|replay [ROUNDS]\n"
                 "       slant-bench-callgrind flatcost [MINUTES]\n"
                 "       slant-bench-callgrind patrol\n");
    return 2;
  }
  if (std::strcmp(argv[1], "patrol") == 0) return patrol();
  if (std::strcmp(argv[1], "flatcost") == 0) {
    const double minutes = argc == 3 ? std::atof(argv[2]) : 30.0;
    if (!(minutes >= 2.0)) {
      std::fprintf(stderr, "slant-bench-callgrind: flatcost needs at least 2 minutes\n");
      return 2;
    }
    return flat_cost(minutes);
  }
  const int rounds = argc == 3 ? std::atoi(argv[2]) : 1;
  const slant::sim::Scenario s = slant::bench::clutter_scenario();
  const slant::Config config = slant::bench::config_for(s);
  long scans = 0;
  if (std::strcmp(argv[1], "pipeline") == 0) {
    const slant::bench::DecodedFlight f = slant::bench::decode_flight(s);
    for (int k = 0; k < rounds; ++k) {
      auto pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
      auto nav = std::make_unique<slant::NavBuffer>();
      slant::bench::play(f, *nav, [&](std::size_t, const slant::Scan& scan) {
        if (pipeline->process(scan, *nav).pose_status == slant::PoseStatus::kOk) ++scans;
      });
    }
  } else if (std::strcmp(argv[1], "scip") == 0) {
    const slant::bench::WireFlight w = slant::bench::wire_flight(s);
    Sink sink;
    slant::hokuyo::ScipParser parser(sink);
    for (int k = 0; k < rounds; ++k) {
      for (const auto& r : w.records) {
        if (r.channel == 1) parser.feed(reinterpret_cast<const char*>(w.bytes.data() + r.offset), r.size);
      }
    }
    if (sink.errors != 0) {
      std::fprintf(stderr, "slant-bench-callgrind: %ld parser errors\n", sink.errors);
      return 1;
    }
    scans = sink.scans;
  } else if (std::strcmp(argv[1], "replay") == 0) {
    const slant::bench::WireFlight w = slant::bench::wire_flight(s);
    for (int k = 0; k < rounds; ++k) {
      slant::OnboardChain chain(config, {});
      for (const auto& r : w.records) {
        if (r.channel == 1) {
          chain.scanner_bytes(w.bytes.data() + r.offset, r.size, r.t_ns);
        } else {
          chain.nav_datagram(w.bytes.data() + r.offset, r.size, r.t_ns);
        }
      }
      scans += static_cast<long>(chain.counters().scans_processed);
    }
  } else {
    std::fprintf(stderr, "slant-bench-callgrind: unknown mode %s\n", argv[1]);
    return 2;
  }
  std::printf("scans %ld\n", scans);
  return 0;
}
