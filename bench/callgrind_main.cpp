// slant-bench-callgrind: the work whose instructions bench/callgrind.sh counts.
//   slant-bench-callgrind pipeline|scip|replay [ROUNDS]
// Flies imav2010-clutter in memory (set-up, not counted: callgrind collects only
// inside the function named by --toggle-collect), then runs ROUNDS passes over
// its 480 scans through the Pipeline, the ScipParser or the whole OnboardChain,
// and prints how many scans went through, for the per-scan division.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "flight.hpp"
#include "onboard_chain.hpp"
#include "slant/hokuyo/parser.hpp"
#include "slant/pipeline.hpp"

namespace {

class Sink : public slant::hokuyo::ScipListener {
 public:
  void on_scan(const slant::Scan&, const slant::hokuyo::ScipReplyInfo&) override { ++scans; }
  void on_reply(const slant::hokuyo::ScipReplyInfo&, const slant::hokuyo::ScipReplyLines&) override {}
  void on_error(const slant::hokuyo::ScipError&) override { ++errors; }
  long scans = 0, errors = 0;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: slant-bench-callgrind pipeline|scip|replay [ROUNDS]\n");
    return 2;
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
      for (const auto& item : f.order) {
        if (item.kind == slant::bench::FlightEvent::Kind::kNav) {
          nav->add(f.navs[item.index].attitude);
          nav->add(f.navs[item.index].position);
        } else if (pipeline->process(f.scans[item.index], *nav).pose_status ==
                   slant::PoseStatus::kOk) {
          ++scans;
        }
      }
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
