#include "flight.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

#include "slant/geometry.hpp"
#include "slant/hokuyo/encoder.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/nav.hpp"
#include "slant/slog/writer.hpp"

namespace slant::bench {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

std::string md_request(const sim::Scenario& s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "MD%04d%04d01000", s.sensor.first_step, s.sensor.last_step);
  return buf;
}
}  // namespace

sim::Scenario clutter_scenario() {
  return sim::load_scenario(SLANT_SOURCE_DIR "/scenarios/imav2010-clutter.toml");
}

sim::Scenario long_clutter_scenario(double duration_s, double spacing_m) {
  sim::Scenario s = clutter_scenario();
  s.name = "imav2010-clutter-long";
  const std::array<double, 3> start = s.flight.waypoints.front();
  const double length_m = s.flight.speed_mps * duration_s;
  s.flight.waypoints = {start, {start[0] + length_m, start[1], start[2]}};
  const std::vector<sim::ObjectSpec> field = s.objects;
  s.objects.clear();
  const int copies = static_cast<int>(std::ceil((length_m + start[0]) / spacing_m)) + 1;
  for (int k = 0; k < copies; ++k) {
    const double dn = k * spacing_m;
    for (sim::ObjectSpec o : field) {
      o.center[0] += dn;
      o.from[0] += dn;
      o.to[0] += dn;
      s.objects.push_back(o);
    }
  }
  s.duration_s = 0.0;
  s.gate.present = false;  // many gates now; no single truth
  sim::validate_scenario(s);
  return s;
}

sim::Scenario patrol_scenario() {
  return sim::load_scenario(SLANT_SOURCE_DIR "/bench/patrol.toml");
}

Laps laps_of(const sim::Scenario& s) {
  Laps laps;
  const auto& w = s.flight.waypoints;
  double length_m = 0.0;
  int returns = 0;
  for (std::size_t i = 1; i < w.size(); ++i) {
    length_m += std::sqrt((w[i][0] - w[i - 1][0]) * (w[i][0] - w[i - 1][0]) +
                          (w[i][1] - w[i - 1][1]) * (w[i][1] - w[i - 1][1]) +
                          (w[i][2] - w[i - 1][2]) * (w[i][2] - w[i - 1][2]));
    if (w[i] == w.front()) ++returns;
  }
  laps.count = std::max(1, returns);
  laps.period_s = length_m / laps.count / s.flight.speed_mps;
  laps.start_s = s.flight.start_hold_s;
  return laps;
}

int Laps::lap_of(std::int64_t t_ns) const {
  if (!(period_s > 0.0)) return 0;
  const double k = std::floor((static_cast<double>(t_ns) * 1e-9 - start_s) / period_s);
  return static_cast<int>(std::clamp(k, 0.0, static_cast<double>(count - 1)));
}

Config config_for(const sim::Scenario& s) {
  Config c;
  c.pipeline.mount.kappa_rad = s.mount.kappa_deg * kDeg;
  c.pipeline.mount.lever_arm_body =
      Eigen::Vector3d(s.mount.lever_arm_m[0], s.mount.lever_arm_m[1], s.mount.lever_arm_m[2]);
  c.pipeline.mount.upside_down = s.mount.upside_down;
  return c;
}

FlightStream::FlightStream(const sim::Scenario& s)
    : sim_(std::make_unique<sim::Simulator>(s)),
      sim_scan_(std::make_unique<sim::SimScan>()),
      first_step_(s.sensor.first_step),
      count_(s.sensor.last_step - s.sensor.first_step + 1) {
  scan_.first_step = s.sensor.first_step;
  scan_.last_step = s.sensor.last_step;
  scan_.cluster = 1;
  scan_.count = count_;
  scan_.step_period_ns =
      static_cast<std::int64_t>(std::llround(sim_->turn_period_s() * 1e9 / kStepsPerTurn));
}

bool FlightStream::next(FlightEvent& event) {
  sim::Simulator::Event kind{};
  if (!sim_->next(kind, *sim_scan_, sim_nav_)) return false;
  if (kind == sim::Simulator::Event::kScan) {
    event.kind = FlightEvent::Kind::kScan;
    event.t_arrival_ns = sim_scan_->t_last_byte_ns;
    scan_.t_step0_ns = sim_scan_->t_step0_ns;
    scan_.sensor_time_ms = sim_scan_->sensor_time_ms;
    std::copy_n(sim_scan_->range_mm.begin() + first_step_, count_, scan_.range_mm.begin());
  } else {
    event.kind = FlightEvent::Kind::kNav;
    event.t_arrival_ns = sim_nav_.t_arrival_ns;
    const std::int64_t t_valid_ns = std::int64_t{sim_nav_.time_boot_ms} * 1'000'000;
    attitude_.t_ns = t_valid_ns;
    attitude_.q_ned_body =
        quaternion_from_euler(sim_nav_.roll_rad, sim_nav_.pitch_rad, sim_nav_.yaw_rad);
    position_.t_ns = t_valid_ns;
    position_.p_ned = sim_nav_.p_ned;
    position_.v_ned = sim_nav_.v_ned;
  }
  return true;
}

DecodedFlight decode_flight(const sim::Scenario& s, bool with_hit_truth) {
  DecodedFlight f;
  FlightStream stream(s);
  f.scans.reserve(static_cast<std::size_t>(stream.simulator().scan_count()));
  f.navs.reserve(static_cast<std::size_t>(stream.simulator().nav_count()));
  FlightEvent e;
  while (stream.next(e)) {
    if (e.kind == FlightEvent::Kind::kScan) {
      f.order.push_back({e.kind, f.scans.size()});
      f.scans.push_back(stream.scan());
      if (with_hit_truth) f.hits.push_back(stream.sim_scan().hit);
    } else {
      f.order.push_back({e.kind, f.navs.size()});
      f.navs.push_back({stream.attitude(), stream.position()});
    }
  }
  return f;
}

WireFlight wire_flight(const sim::Scenario& s) {
  WireFlight f;
  sim::Simulator sim(s);
  const std::string request = md_request(s);
  std::array<char, 64> echo_buf{};
  const std::string_view echo = hokuyo::scan_echo(request, 0, echo_buf.data(), echo_buf.size());
  const int first = s.sensor.first_step;
  const int count = s.sensor.last_step - first + 1;
  mavlink::Sender sender(1, 1);
  auto scan = std::make_unique<sim::SimScan>();
  sim::SimNav nav{};
  sim::Simulator::Event kind{};
  std::array<char, 16384> buf{};
  while (sim.next(kind, *scan, nav)) {
    std::size_t n = 0;
    WireFlight::Record r{};
    if (kind == sim::Simulator::Event::kScan) {
      n = hokuyo::encode_scan_reply(echo, "99", scan->sensor_time_ms, scan->range_mm.data() + first,
                                    count, 3, nullptr, buf.data(), buf.size());
      r.channel = 1;
      r.t_ns = scan->t_last_byte_ns;
      ++f.scans;
      f.scan_bytes += n;
    } else {
      auto* out = reinterpret_cast<std::uint8_t*>(buf.data());
      n = sender.encode_attitude(out, buf.size(), nav.time_boot_ms,
                                 static_cast<float>(nav.roll_rad),
                                 static_cast<float>(nav.pitch_rad), static_cast<float>(nav.yaw_rad));
      n += sender.encode_local_position_ned(
          out + n, buf.size() - n, nav.time_boot_ms, static_cast<float>(nav.p_ned.x()),
          static_cast<float>(nav.p_ned.y()), static_cast<float>(nav.p_ned.z()),
          static_cast<float>(nav.v_ned.x()), static_cast<float>(nav.v_ned.y()),
          static_cast<float>(nav.v_ned.z()));
      r.channel = 3;
      r.t_ns = nav.t_arrival_ns;
    }
    if (n == 0) throw std::runtime_error("bench: could not encode a simulated event");
    r.offset = f.bytes.size();
    r.size = n;
    f.bytes.insert(f.bytes.end(), buf.data(), buf.data() + n);
    f.records.push_back(r);
  }
  return f;
}

std::string write_recording(const sim::Scenario& s, const WireFlight& flight,
                            const std::string& path) {
  char meta[256];
  std::snprintf(meta, sizeof meta,
                "[sensor]\nmodel = \"UTM-30LX\"\n[mount]\nkappa_deg = %.17g\n"
                "lever_arm_m = [%.17g, %.17g, %.17g]\nupside_down = %s\n",
                s.mount.kappa_deg, s.mount.lever_arm_m[0], s.mount.lever_arm_m[1],
                s.mount.lever_arm_m[2], s.mount.upside_down ? "true" : "false");
  slog::Writer writer;
  slog::WriterOptions options;
  options.sync_interval_ns = 3'600'000'000'000;  // set-up only: no need to wait for the disk
  slog::WriteStatus st = writer.open(path, meta, options);
  for (const WireFlight::Record& r : flight.records) {
    if (!st.ok()) break;
    st = writer.append(static_cast<slog::Channel>(r.channel), r.t_ns, flight.bytes.data() + r.offset,
                       r.size);
  }
  if (st.ok()) st = writer.close();
  if (!st.ok()) throw std::runtime_error(slog::describe(st, path));
  return path;
}

TimeStats time_stats(std::vector<double> samples_us) {
  TimeStats t;
  if (samples_us.empty()) return t;
  std::sort(samples_us.begin(), samples_us.end());
  const std::size_t n = samples_us.size();
  t.mean_us = std::accumulate(samples_us.begin(), samples_us.end(), 0.0) / static_cast<double>(n);
  t.median_us = n % 2 ? samples_us[n / 2] : 0.5 * (samples_us[n / 2 - 1] + samples_us[n / 2]);
  t.p99_us = samples_us[std::min(n - 1, static_cast<std::size_t>(0.99 * static_cast<double>(n)))];
  t.max_us = samples_us.back();
  return t;
}

}  // namespace slant::bench
