// slant-bench: the per-scan costs of the onboard code on a simulated flight over
// the IMAV 2010 field with its clutter (scenarios/imav2010-clutter.toml).
//   slant-bench [--flight-minutes=30] [Google Benchmark flags]
// Per-scan times are taken one scan at a time (steady_clock around the call)
// and reported as counters: median_us, p99_us, max_us. `make bench` runs it and
// bench/report.py prints the table against the performance targets.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include "flight.hpp"
#include "slant/onboard_chain.hpp"
#include "slant/hokuyo/parser.hpp"
#include "slant/pipeline.hpp"
#include "slant/slog/reader.hpp"

namespace {

using slant::bench::DecodedFlight;
using slant::bench::FlightEvent;
using Clock = std::chrono::steady_clock;

double g_flight_minutes = 30.0;

double micros(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

// CPU time of this thread [us]: per-scan costs that other processes on a
// shared machine do not inflate (the wall clock counts their time slices too).
double thread_cpu_us() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

const slant::sim::Scenario& scenario() {
  static const slant::sim::Scenario s = slant::bench::clutter_scenario();
  return s;
}
const DecodedFlight& decoded() {
  static const DecodedFlight f = slant::bench::decode_flight(scenario());
  return f;
}
const slant::bench::WireFlight& wire() {
  static const slant::bench::WireFlight f = slant::bench::wire_flight(scenario());
  return f;
}
// The recording of the flight, written once per run into the temp directory.
const std::string& recording_path() {
  static const std::string path = [] {
    const std::string p = (std::filesystem::temp_directory_path() /
                           ("slant-bench-" + std::to_string(::getpid()) + ".slog"))
                              .string();
    slant::bench::write_recording(scenario(), wire(), p);
    std::atexit([] { std::remove(recording_path().c_str()); });
    return p;
  }();
  return path;
}

void set_time_counters(benchmark::State& state, std::vector<double> samples_us) {
  const slant::bench::TimeStats t = slant::bench::time_stats(std::move(samples_us));
  state.counters["median_us"] = t.median_us;
  state.counters["p99_us"] = t.p99_us;
  state.counters["max_us"] = t.max_us;
}

// One Pipeline::process() per iteration, the flight's scans in order with the
// navigation samples added as they arrive; the flight restarts (fresh pipeline,
// untimed) when it ends.
void BM_PipelinePerScan(benchmark::State& state) {
  const DecodedFlight& f = decoded();
  const slant::Config config = slant::bench::config_for(scenario());
  auto pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
  auto nav = std::make_unique<slant::NavBuffer>();
  std::vector<double> per_scan_us;
  per_scan_us.reserve(1u << 22);
  std::size_t pos = 0;
  std::int64_t points = 0, valid_heights = 0, gates = 0;
  for (auto _ : state) {
    const slant::Scan* scan = nullptr;
    while (scan == nullptr) {
      if (pos == f.order.size()) {
        state.PauseTiming();
        pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
        nav = std::make_unique<slant::NavBuffer>();
        pos = 0;
        state.ResumeTiming();
      }
      const DecodedFlight::Item& item = f.order[pos++];
      if (item.kind == FlightEvent::Kind::kNav) {
        nav->add(f.navs[item.index].attitude);
        nav->add(f.navs[item.index].position);
      } else {
        scan = &f.scans[item.index];
      }
    }
    const Clock::time_point t0 = Clock::now();
    const slant::ScanResult& r = pipeline->process(*scan, *nav);
    const Clock::time_point t1 = Clock::now();
    benchmark::DoNotOptimize(&r);
    if (per_scan_us.size() < per_scan_us.capacity()) per_scan_us.push_back(micros(t0, t1));
    points += r.n_points;
    valid_heights += r.height.valid() ? 1 : 0;
    gates += r.gate.found ? 1 : 0;
  }
  const auto n = static_cast<double>(state.iterations());
  state.counters["points_per_scan"] = static_cast<double>(points) / n;
  state.counters["height_valid"] = static_cast<double>(valid_heights) / n;
  state.counters["gate_found"] = static_cast<double>(gates) / n;
  state.SetItemsProcessed(state.iterations());
  set_time_counters(state, std::move(per_scan_us));
}
BENCHMARK(BM_PipelinePerScan)->Unit(benchmark::kMicrosecond)->MinTime(3.0);

class CountingListener : public slant::hokuyo::ScipListener {
 public:
  void on_scan(const slant::Scan& scan, const slant::hokuyo::ScipReplyInfo&) override {
    ++scans;
    last_count = scan.count;
  }
  void on_reply(const slant::hokuyo::ScipReplyInfo&, const slant::hokuyo::ScipReplyLines&) override {
    ++replies;
  }
  void on_error(const slant::hokuyo::ScipError&) override { ++errors; }
  std::int64_t scans = 0, replies = 0, errors = 0;
  int last_count = 0;
};

// The costliest scan of the flight, without the machine's noise: the flight
// is processed by fresh pipelines `passes` times (the same work each time:
// deterministic), each scan keeps its fastest pass, and the slowest scan of
// those is the figure -- what one scan can cost at worst, preemptions left out.
void BM_PipelineWorstScan(benchmark::State& state) {
  const DecodedFlight& f = decoded();
  const slant::Config config = slant::bench::config_for(scenario());
  constexpr int kPasses = 7;
  std::vector<double> best(f.scans.size(), 1e18);
  for (auto _ : state) {
    for (int pass = 0; pass < kPasses; ++pass) {
      auto pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
      auto nav = std::make_unique<slant::NavBuffer>();
      slant::bench::play(f, *nav, [&](std::size_t index, const slant::Scan& scan) {
        const double t0 = thread_cpu_us();
        const slant::ScanResult& r = pipeline->process(scan, *nav);
        const double t1 = thread_cpu_us();
        benchmark::DoNotOptimize(&r);
        best[index] = std::min(best[index], t1 - t0);
      });
    }
  }
  const auto worst = std::max_element(best.begin(), best.end());
  state.counters["worst_scan_us"] = *worst;
  state.counters["worst_scan_index"] = static_cast<double>(worst - best.begin());
  state.counters["median_scan_us"] = slant::bench::time_stats(best).median_us;
}
BENCHMARK(BM_PipelineWorstScan)->Unit(benchmark::kMillisecond)->Iterations(1);

// One MD reply (1081 steps, 3-char encoding, 3.4 kB) fed to the parser per
// iteration, as the recording's chunks are.
void BM_ScipDecode(benchmark::State& state) {
  const slant::bench::WireFlight& w = wire();
  std::vector<const slant::bench::WireFlight::Record*> scans;
  for (const auto& r : w.records) {
    if (r.channel == 1) scans.push_back(&r);
  }
  CountingListener listener;
  auto parser = std::make_unique<slant::hokuyo::ScipParser>(listener);
  std::size_t i = 0;
  std::int64_t bytes = 0;
  std::vector<double> per_scan_us;
  per_scan_us.reserve(1u << 22);
  for (auto _ : state) {
    const auto* r = scans[i];
    i = (i + 1) % scans.size();
    const auto* data = reinterpret_cast<const char*>(w.bytes.data() + r->offset);
    const Clock::time_point t0 = Clock::now();
    parser->feed(data, r->size);
    const Clock::time_point t1 = Clock::now();
    if (per_scan_us.size() < per_scan_us.capacity()) per_scan_us.push_back(micros(t0, t1));
    bytes += static_cast<std::int64_t>(r->size);
  }
  if (listener.scans != state.iterations() || listener.errors != 0 || listener.last_count != 1081) {
    state.SkipWithError("the parser did not deliver every scan intact");
  }
  state.SetItemsProcessed(listener.scans);
  state.SetBytesProcessed(bytes);
  set_time_counters(state, std::move(per_scan_us));
}
BENCHMARK(BM_ScipDecode)->Unit(benchmark::kMicrosecond)->MinTime(2.0);

// The whole recording read record by record (open + mmap + crc of each record).
void BM_RecordingRead(benchmark::State& state) {
  const std::string& path = recording_path();
  slant::slog::Record rec;
  std::int64_t records = 0, bytes = 0;
  for (auto _ : state) {
    slant::slog::Reader reader;
    if (!reader.open(path).ok) {
      state.SkipWithError("cannot open the recording");
      break;
    }
    std::int64_t n = 0;
    while (reader.next(rec)) ++n;
    if (n != static_cast<std::int64_t>(wire().records.size()) || !reader.damage().empty()) {
      state.SkipWithError("the recording did not read back whole");
      break;
    }
    records += n;
    bytes += static_cast<std::int64_t>(reader.size_bytes());
  }
  state.SetItemsProcessed(records);
  state.SetBytesProcessed(bytes);
  state.counters["records"] = static_cast<double>(wire().records.size());
}
BENCHMARK(BM_RecordingRead)->Unit(benchmark::kMillisecond)->MinTime(2.0);

const slant::sim::Scenario& patrol() {
  static const slant::sim::Scenario s = slant::bench::patrol_scenario();
  return s;
}
// The patrol's recording, written once per run (its wire bytes are not kept).
const std::string& patrol_recording_path() {
  static const std::string path = [] {
    const std::string p = (std::filesystem::temp_directory_path() /
                           ("slant-bench-patrol-" + std::to_string(::getpid()) + ".slog"))
                              .string();
    slant::bench::write_recording(patrol(), slant::bench::wire_flight(patrol()), p);
    std::atexit([] { std::remove(patrol_recording_path().c_str()); });
    return p;
  }();
  return path;
}
std::uint64_t patrol_scans() {
  static const std::uint64_t n = static_cast<std::uint64_t>(slant::sim::Simulator(patrol()).scan_count());
  return n;
}

// A whole replay as slant-replay does it: Reader -> OnboardChain (SCIP parser,
// scans placed in time, MAVLink decoder, navigation buffer, pipeline), one
// core. Building the chain (allocating its buffers) is not timed.
void replay(benchmark::State& state, const std::string& path, const slant::Config& config,
            std::uint64_t expected_scans) {
  slant::slog::Record rec;
  std::int64_t scans = 0, gate_scans = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::int64_t gates = 0;
    auto chain = std::make_unique<slant::OnboardChain>(
        config, [&gates](const slant::ScanResult& r, const slant::Scan&, std::int64_t) {
          gates += r.gate.found ? 1 : 0;
        });
    slant::slog::Reader reader;
    const bool opened = reader.open(path).ok;
    state.ResumeTiming();
    if (!opened) {
      state.SkipWithError("cannot open the recording");
      break;
    }
    while (reader.next(rec)) {
      if (rec.channel == slant::slog::Channel::kScannerRx) {
        chain->scanner_bytes(rec.payload.data(), rec.payload.size(), rec.t_ns);
      } else if (rec.channel == slant::slog::Channel::kNavRx) {
        chain->nav_datagram(rec.payload.data(), rec.payload.size(), rec.t_ns);
      }
    }
    state.PauseTiming();
    const auto& c = chain->counters();
    if (c.scans_processed != expected_scans || c.scans_without_nav > 2) {
      state.SkipWithError("the replay did not process every scan with navigation");
    }
    scans += static_cast<std::int64_t>(c.scans_processed);
    gate_scans += gates;
    chain.reset();
    state.ResumeTiming();
  }
  state.SetItemsProcessed(scans);
  state.counters["scans_per_s"] =
      benchmark::Counter(static_cast<double>(scans), benchmark::Counter::kIsRate);
  state.counters["gate_found"] = scans ? static_cast<double>(gate_scans) / static_cast<double>(scans) : 0.0;
}

void BM_Replay(benchmark::State& state) {
  replay(state, recording_path(), slant::bench::config_for(scenario()), wire().scans);
}
BENCHMARK(BM_Replay)->Unit(benchmark::kMillisecond)->MinTime(3.0);

// The same over the patrol (bench/patrol.toml: seven laps over the gate, the
// same boxes hit again on every lap).
void BM_ReplayPatrol(benchmark::State& state) {
  replay(state, patrol_recording_path(), slant::bench::config_for(patrol()), patrol_scans());
}
BENCHMARK(BM_ReplayPatrol)->Unit(benchmark::kMillisecond)->MinTime(3.0);

// Flat cost over a long flight: the field repeated every 100 m, flown straight
// for --flight-minutes (30); per-scan thread CPU times of the first and the
// last minute.
void BM_FlatCost(benchmark::State& state) {
  const slant::sim::Scenario s = slant::bench::long_clutter_scenario(g_flight_minutes * 60.0);
  const slant::Config config = slant::bench::config_for(s);
  for (auto _ : state) {
    slant::bench::FlightStream stream(s);
    const std::int64_t total = stream.simulator().scan_count();
    const std::int64_t minute = static_cast<std::int64_t>(std::llround(60.0 * s.sensor.rate_hz));
    auto pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
    auto nav = std::make_unique<slant::NavBuffer>();
    std::vector<double> first, last;
    first.reserve(static_cast<std::size_t>(minute));
    last.reserve(static_cast<std::size_t>(minute));
    int max_boxes = 0;
    double first_boxes = 0, last_boxes = 0;  // boxes alive, summed over each minute
    const std::int64_t scans = slant::bench::play(
        stream, *nav, [&](std::int64_t index, const slant::Scan& scan) {
          const double t0 = thread_cpu_us();
          const slant::ScanResult& r = pipeline->process(scan, *nav);
          const double t1 = thread_cpu_us();
          benchmark::DoNotOptimize(&r);
          if (index < minute) {
            first.push_back(t1 - t0);
            first_boxes += pipeline->boxes().size();
          }
          if (index >= total - minute) {
            last.push_back(t1 - t0);
            last_boxes += pipeline->boxes().size();
          }
          max_boxes = std::max(max_boxes, pipeline->boxes().size());
        });
    const slant::bench::TimeStats a = slant::bench::time_stats(first);
    const slant::bench::TimeStats b = slant::bench::time_stats(last);
    state.counters["scans"] = static_cast<double>(scans);
    state.counters["first_min_mean_us"] = a.mean_us;
    state.counters["last_min_mean_us"] = b.mean_us;
    state.counters["first_min_median_us"] = a.median_us;
    state.counters["last_min_median_us"] = b.median_us;
    state.counters["ratio_mean"] = a.mean_us > 0 ? b.mean_us / a.mean_us : 0.0;
    state.counters["ratio_median"] = a.median_us > 0 ? b.median_us / a.median_us : 0.0;
    state.counters["first_min_p99_us"] = a.p99_us;
    state.counters["last_min_p99_us"] = b.p99_us;
    state.counters["first_min_boxes"] = first_boxes / static_cast<double>(std::max<std::size_t>(1, first.size()));
    state.counters["last_min_boxes"] = last_boxes / static_cast<double>(std::max<std::size_t>(1, last.size()));
    state.counters["max_boxes"] = max_boxes;
    state.counters["boxes_created"] = static_cast<double>(pipeline->boxes().boxes_created());
    state.counters["boxes_retired"] = static_cast<double>(pipeline->boxes().boxes_retired());
  }
}
BENCHMARK(BM_FlatCost)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

int main(int argc, char** argv) {
  // Our own flag first; the rest goes to Google Benchmark.
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    constexpr const char* kFlag = "--flight-minutes=";
    if (std::strncmp(argv[i], kFlag, std::strlen(kFlag)) == 0) {
      g_flight_minutes = std::atof(argv[i] + std::strlen(kFlag));
      if (!(g_flight_minutes >= 2.0)) {
        std::fprintf(stderr, "slant-bench: %s: needs at least 2 minutes\n", argv[i]);
        return 2;
      }
    } else {
      args.push_back(argv[i]);
    }
  }
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  if (benchmark::ReportUnrecognizedArguments(n, args.data())) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
