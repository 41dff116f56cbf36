// Simulator speed: a 60 s flight (2400 scans x 1081 rays + 3001 nav samples),
// flat IMAV 2010 gate and the cluttered scene on rough ground. Run:
//   bench_sim --benchmark_min_time=2
#include <memory>
#include <string>

#include <benchmark/benchmark.h>

#include "slant/sim/simulator.hpp"

namespace {

void fly_60_s(benchmark::State& state, const char* scenario_file) {
  slant::sim::Scenario s =
      slant::sim::load_scenario(std::string(SLANT_SOURCE_DIR) + "/scenarios/" + scenario_file);
  s.flight.waypoints = {{-150.0, 0.0, -3.0}, {150.0, 0.0, -3.0}};  // 60 s at 5 m/s
  s.duration_s = 0.0;
  auto scan = std::make_unique<slant::sim::SimScan>();
  slant::sim::SimNav nav{};
  slant::sim::Simulator::Event kind{};
  std::int64_t scans = 0;
  for (auto _ : state) {
    slant::sim::Simulator sim(s);
    while (sim.next(kind, *scan, nav)) {
      if (kind == slant::sim::Simulator::Event::kScan) ++scans;
      benchmark::DoNotOptimize(scan->range_mm[540]);
    }
  }
  state.counters["scans/s"] =
      benchmark::Counter(static_cast<double>(scans), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK_CAPTURE(fly_60_s, imav2010, "imav2010.toml")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(fly_60_s, imav2010_clutter, "imav2010-clutter.toml")
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
