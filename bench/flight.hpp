#pragma once
// Simulated flights for the benchmarks: the scenario of the field (with its
// clutter) flown by slant::sim, delivered either as decoded scans and
// navigation samples (what the driver and the MAVLink decoder hand the
// pipeline) or as the bytes the links carry (SCIP replies, MAVLink datagrams,
// a .slog recording). Everything here is set-up work, outside the timings.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "slant/config_file.hpp"
#include "slant/nav_buffer.hpp"
#include "slant/scan.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/simulator.hpp"

namespace slant::bench {

// The scenario every benchmark flies: scenarios/imav2010-clutter.toml (gate with
// flags and wires, bumps, decoys), 12 s at 5 m/s, 480 scans.
sim::Scenario clutter_scenario();

// The same field repeated every `spacing_m` metres along north, flown straight
// for `duration_s`: a long flight over fresh obstacles (boxes far behind retire).
sim::Scenario long_clutter_scenario(double duration_s, double spacing_m = 100.0);

// The patrol every revisit benchmark flies: bench/patrol.toml (the same gate and
// clutter, seven laps of a 160 m rectangle, 11 200 scans), where the same boxes
// are hit again on every lap.
sim::Scenario patrol_scenario();

// Laps of a flight whose waypoints go round: how often the path comes back to
// its first waypoint (1 for a flight that does not), and the time of one lap
// (path length / laps / speed; the start hold comes before the first lap).
struct Laps {
  int count = 1;
  double period_s = 0.0;
  double start_s = 0.0;  // flight.start_hold_s
  // The lap a moment of the flight falls in: 0 .. count - 1 (a final hover
  // counts with the last lap).
  int lap_of(std::int64_t t_ns) const;
};
Laps laps_of(const sim::Scenario& s);

// The pipeline configuration that matches a scenario's mount.
Config config_for(const sim::Scenario& s);

// One simulator event in arrival order, as the pipeline's inputs.
struct FlightEvent {
  enum class Kind { kScan, kNav } kind = Kind::kScan;
  std::int64_t t_arrival_ns = 0;
};

// Streams a flight: next() fills either the decoded scan (placed in true time,
// as a driver with a perfect clock filter would) or one attitude + one
// position sample (stamped with their validity time). No allocation per event.
class FlightStream {
 public:
  explicit FlightStream(const sim::Scenario& s);
  bool next(FlightEvent& event);
  const Scan& scan() const { return scan_; }
  const AttitudeSample& attitude() const { return attitude_; }
  const PositionSample& position() const { return position_; }
  const sim::Simulator& simulator() const { return *sim_; }
  const sim::SimScan& sim_scan() const { return *sim_scan_; }

 private:
  std::unique_ptr<sim::Simulator> sim_;
  std::unique_ptr<sim::SimScan> sim_scan_;
  sim::SimNav sim_nav_{};
  Scan scan_;
  AttitudeSample attitude_;
  PositionSample position_;
  int first_step_ = 0;
  int count_ = 0;
};

// Plays a streamed flight to its end: each navigation sample into `nav`, each
// scan to on_scan(scan index, scan); returns the number of scans.
template <typename OnScan>
std::int64_t play(FlightStream& stream, NavBuffer& nav, OnScan&& on_scan) {
  std::int64_t index = 0;
  FlightEvent e;
  while (stream.next(e)) {
    if (e.kind == FlightEvent::Kind::kNav) {
      nav.add(stream.attitude());
      nav.add(stream.position());
    } else {
      on_scan(index++, stream.scan());
    }
  }
  return index;
}

// A whole flight in memory, decoded: scans and navigation in arrival order.
struct DecodedFlight {
  struct Item {
    FlightEvent::Kind kind;
    std::size_t index;  // into scans or navs
  };
  struct Nav {
    AttitudeSample attitude;
    PositionSample position;
  };
  std::vector<Scan> scans;
  std::vector<Nav> navs;
  std::vector<Item> order;
  // Per scan, the simulator's truth of what each step's return came from
  // (SimScan::hit); empty unless decode_flight was asked for it.
  std::vector<std::array<std::int32_t, kMaxSteps>> hits;
};
DecodedFlight decode_flight(const sim::Scenario& s, bool with_hit_truth = false);

// Plays a decoded flight in arrival order: each navigation sample into `nav`,
// each scan to on_scan(scan index, scan).
template <typename OnScan>
void play(const DecodedFlight& f, NavBuffer& nav, OnScan&& on_scan) {
  for (const DecodedFlight::Item& item : f.order) {
    if (item.kind == FlightEvent::Kind::kNav) {
      nav.add(f.navs[item.index].attitude);
      nav.add(f.navs[item.index].position);
    } else {
      on_scan(item.index, f.scans[item.index]);
    }
  }
}

// The same flight as link bytes: every scan as one SCIP MD reply (the bytes
// the UTM-30LX sends), every navigation sample as one MAVLink 2 datagram
// (ATTITUDE + LOCAL_POSITION_NED, as the simulator records them).
struct WireFlight {
  struct Record {
    std::uint8_t channel;  // slog channel: 1 scanner rx, 3 navigation rx
    std::int64_t t_ns;
    std::size_t offset;  // into bytes
    std::size_t size;
  };
  std::vector<std::uint8_t> bytes;
  std::vector<Record> records;
  std::size_t scans = 0;
  std::size_t scan_bytes = 0;  // SCIP bytes only
};
WireFlight wire_flight(const sim::Scenario& s);

// Writes the wire flight as a .slog recording (with the scenario's mount in its
// meta) and returns the path; throws std::runtime_error on a write error.
std::string write_recording(const sim::Scenario& s, const WireFlight& flight,
                            const std::string& path);

// Statistics of per-scan times.
struct TimeStats {
  double mean_us = 0, median_us = 0, p99_us = 0, max_us = 0;
};
TimeStats time_stats(std::vector<double> samples_us);

}  // namespace slant::bench
