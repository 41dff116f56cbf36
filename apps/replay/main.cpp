// slant-replay: the onboard parsers and pipeline over a recording (cli.md).
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include "slant/onboard_chain.hpp"
#include "slant/cli_parse.hpp"
#include "slant/config_file.hpp"
#include "slant/slog/reader.hpp"

namespace {

using slant::ScanResult;

// The classified cloud, streamed: the vertex count is patched in at the end.
class PlyWriter {
 public:
  bool open(const std::string& path) {
    f_ = std::fopen(path.c_str(), "wb");
    if (!f_) return false;
    std::fprintf(f_, "ply\nformat ascii 1.0\ncomment slant classified points: ground green, obstacle red\n");
    count_pos_ = std::ftell(f_);
    std::fprintf(f_, "element vertex %012" PRIu64 "\n", std::uint64_t{0});
    std::fprintf(f_, "property float x\nproperty float y\nproperty float z\n"
                     "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                     "property uchar obstacle\nend_header\n");
    return true;
  }
  void add(const ScanResult& r) {
    if (!f_) return;
    for (int i = 0; i < r.n_points; ++i) {
      const slant::ClassifiedPoint& p = r.points[static_cast<std::size_t>(i)];
      if (p.cls == slant::PointClass::kUnclassified) continue;
      const bool obstacle = p.cls == slant::PointClass::kObstacle;
      // x = north, y = east, z = up, so viewers show the scene the right way up.
      std::fprintf(f_, "%.3f %.3f %.3f %d %d %d %d\n", p.p_ned.x(), p.p_ned.y(), -p.p_ned.z(),
                   obstacle ? 220 : 40, obstacle ? 40 : 170, 40, obstacle ? 1 : 0);
      ++count_;
    }
  }
  bool close() {
    if (!f_) return true;
    std::fseek(f_, count_pos_, SEEK_SET);
    std::fprintf(f_, "element vertex %012" PRIu64 "\n", count_);
    const bool ok = std::fclose(f_) == 0;
    f_ = nullptr;
    return ok;
  }

 private:
  std::FILE* f_ = nullptr;
  long count_pos_ = 0;
  std::uint64_t count_ = 0;
};

void write_vec(std::FILE* f, const Eigen::Vector3d& v) {
  std::fprintf(f, "[%.4f, %.4f, %.4f]", v.x(), v.y(), v.z());
}

bool write_final(const std::string& path, const slant::OnboardChain& chain, slant::GateMethod method) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return false;
  const slant::BoxMerger& boxes = chain.pipeline().boxes();
  std::fprintf(f, "{\n  \"boxes\": [");
  for (int i = 0; i < boxes.size(); ++i) {
    const slant::Box& b = boxes[i];
    std::fprintf(f, "%s\n    {\"id\": %u, \"min\": ", i ? "," : "", b.id);
    write_vec(f, b.min_ned);
    std::fprintf(f, ", \"max\": ");
    write_vec(f, b.max_ned);
    std::fprintf(f, ", \"centroid\": ");
    write_vec(f, b.centroid());
    std::fprintf(f, ", \"hits\": %d}", b.hits);
  }
  std::fprintf(f, "%s],\n  \"gate\": ", boxes.size() ? "\n  " : "");
  const slant::ReportedGate g = chain.pipeline().flight_gate();
  if (g.found) {
    std::fprintf(f, "{\"left\": ");
    write_vec(f, g.left_ned);
    std::fprintf(f, ", \"right\": ");
    write_vec(f, g.right_ned);
    std::fprintf(f, ", \"center\": ");
    write_vec(f, g.center_ned);
    std::fprintf(f, ", \"width_m\": %.4f, \"hits\": %d, \"passage\": [%.4f, %.4f], \"method\": \"%s\"}", g.width_m,
                 g.hits, g.normal_ne.x(), g.normal_ne.y(), slant::to_string(method));
  } else {
    std::fprintf(f, "null");
  }
  std::fprintf(f, ",\n  \"scans\": %" PRIu64 ",\n  \"scans_rejected\": %" PRIu64 "\n}\n",
               chain.counters().scans_processed, chain.parser().counters().scans_rejected);
  return std::fclose(f) == 0;
}

// --stream: one JSON object a line (cli.md, tools/export/README.md). The first line
// describes the run, then one line per processed scan, as the pipeline saw it.
void write_stream_header(std::FILE* f, const slant::Config& config, const std::string& log_path) {
  const slant::Mount& m = config.pipeline.mount;
  std::fprintf(f, "{\"type\": \"header\", \"format\": 1, \"log\": \"");
  for (const char c : log_path) {
    if (c == '"' || c == '\\') std::fputc('\\', f);
    if (static_cast<unsigned char>(c) >= 0x20) std::fputc(c, f);
  }
  std::fprintf(f, "\", \"mount\": {\"kappa_rad\": %.9f, \"roll_rad\": %.9f, \"lever_arm_body\": ", m.kappa_rad,
               m.roll_rad);
  write_vec(f, m.lever_arm_body);
  const Eigen::Isometry3d t = slant::laser_to_body(m);
  const Eigen::Quaterniond q(t.rotation());
  std::fprintf(f, ", \"upside_down\": %s, \"q_body_laser\": [%.9f, %.9f, %.9f, %.9f]}, \"height_method\": \"%s\", "
                  "\"gate_method\": \"%s\", \"max_range_m\": %.3f, \"step_angle_rad\": %.12f, \"front_step\": %d}\n",
               m.upside_down ? "true" : "false", q.w(), q.x(), q.y(), q.z(),
               slant::to_string(config.pipeline.height_method), slant::to_string(config.pipeline.gate_method),
               config.pipeline.max_range_m, slant::kStepAngleRad, slant::kFrontStep);
}

void write_stream_scan(std::FILE* f, const ScanResult& r, const slant::Scan& scan, std::int64_t t_arrival_ns,
                       const slant::OnboardChain& chain, slant::GateMethod method, std::uint64_t damaged) {
  std::fprintf(f, "{\"type\": \"scan\", \"scan\": %" PRId64 ", \"t_ns\": %" PRId64 ", \"t_mid_ns\": %" PRId64
               ", \"t_step0_ns\": %" PRId64 ", \"step_period_ns\": %" PRId64 ", \"first_step\": %d, \"cluster\": %d",
               r.scan_index - 1, t_arrival_ns, r.t_ns, scan.t_step0_ns, scan.step_period_ns, scan.first_step,
               scan.cluster);
  std::fprintf(f, ", \"ranges_mm\": [");
  for (int i = 0; i < scan.count; ++i) {
    std::fprintf(f, i ? ",%u" : "%u", scan.range_mm[static_cast<std::size_t>(i)]);
  }
  std::fprintf(f, "], \"pose\": ");
  if (r.pose_status == slant::PoseStatus::kOk) {
    const Eigen::Quaterniond& q = r.pose.q_ned_body;
    std::fprintf(f, "{\"q_ned_body\": [%.9f, %.9f, %.9f, %.9f], \"p_ned\": ", q.w(), q.x(), q.y(), q.z());
    write_vec(f, r.pose.p_ned);
    std::fprintf(f, ", \"v_ned\": ");
    write_vec(f, r.pose.v_ned);
    std::fprintf(f, "}");
  } else {
    std::fprintf(f, "null");
  }
  const slant::HeightEstimate& h = r.height;
  std::fprintf(f, ", \"height\": {\"valid\": %s, \"height_m\": %.4f, \"sigma_m\": %.4f, \"status\": \"%s\", "
                  "\"source\": \"%s\", \"scan_median_m\": %.4f, \"rays_used\": %d}",
               h.valid() ? "true" : "false", h.height_m, h.sigma_m, slant::to_string(h.status),
               slant::to_string(h.source), h.scan_median_m, h.rays_used);
  const slant::GroundPlane& pl = r.plane;
  std::fprintf(f, ", \"plane\": {\"valid\": %s, \"point_ned\": ", pl.valid ? "true" : "false");
  write_vec(f, pl.point_ned);
  std::fprintf(f, ", \"up_ned\": ");
  write_vec(f, pl.up_ned);
  std::fprintf(f, ", \"scan_dir\": ");
  write_vec(f, pl.scan_dir);
  std::fprintf(f, ", \"track_dir\": ");
  write_vec(f, pl.track_dir);
  std::fprintf(f, ", \"lift_m\": %.3f}", pl.lift_m);
  // Points as flat [n, e, d, step, class] rows; class 0 ground, 1 obstacle, 2 unclassified.
  std::fprintf(f, ", \"ground_points\": %d, \"obstacle_points\": %d, \"points\": [", r.ground_points,
               r.obstacle_points);
  for (int i = 0; i < r.n_points; ++i) {
    const slant::ClassifiedPoint& p = r.points[static_cast<std::size_t>(i)];
    std::fprintf(f, "%s[%.3f,%.3f,%.3f,%d,%d]", i ? "," : "", p.p_ned.x(), p.p_ned.y(), p.p_ned.z(), p.step,
                 static_cast<int>(p.cls));
  }
  // Boxes alive after this scan: [id, min n, e, d, max n, e, d, hits].
  const slant::BoxMerger& boxes = chain.pipeline().boxes();
  std::fprintf(f, "], \"boxes\": [");
  for (int i = 0; i < boxes.size(); ++i) {
    const slant::Box& b = boxes[i];
    std::fprintf(f, "%s[%u,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%d]", i ? "," : "", b.id, b.min_ned.x(), b.min_ned.y(),
                 b.min_ned.z(), b.max_ned.x(), b.max_ned.y(), b.max_ned.z(), b.hits);
  }
  const slant::ReportedGate g = slant::reported_gate(r, method);
  const slant::TrackedGate& tg = r.tracked;
  std::fprintf(f, "], \"gate\": {\"found\": %s, \"state\": \"%s\", \"left_ned\": ", g.found ? "true" : "false",
               method == slant::GateMethod::kTracker ? slant::to_string(tg.state) : (g.found ? "found" : "none"));
  write_vec(f, g.left_ned);
  std::fprintf(f, ", \"right_ned\": ");
  write_vec(f, g.right_ned);
  std::fprintf(f, ", \"center_ned\": ");
  write_vec(f, g.center_ned);
  std::fprintf(f, ", \"waypoint_ned\": ");
  write_vec(f, g.waypoint_ned);
  std::fprintf(f, ", \"normal_ne\": [%.4f, %.4f], \"width_m\": %.4f, \"hits\": %d, \"candidates\": %d}",
               g.normal_ne.x(), g.normal_ne.y(), g.width_m, g.hits, g.candidates);
  const auto& pc = chain.parser().counters();
  const auto& nc = chain.nav_decoder().counters();
  const auto& cc = chain.counters();
  std::fprintf(f, ", \"health\": {\"scans_processed\": %" PRIu64 ", \"scans_rejected\": %" PRIu64
                  ", \"scans_without_nav\": %" PRIu64 ", \"nav_samples\": %" PRIu64 ", \"nav_datagrams\": %" PRIu64
                  ", \"nav_dropped\": %" PRIu64 ", \"damaged_records\": %" PRIu64 ", \"boxes_alive\": %d}}\n",
               cc.scans_processed, pc.scans_rejected, cc.scans_without_nav, cc.nav_samples, nc.datagrams,
               nc.total_dropped(), damaged, boxes.size());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"slant-replay: runs the onboard parsers and pipeline over a .slog recording"};
  std::string log_path, config_path, csv_path, final_path, ply_path, candidates_path, stream_path;
  bool realtime = false;
  app.add_option("log", log_path, "recording (.slog)")->required();
  app.add_option("--config", config_path, "configuration file (TOML); the recording's [mount] is used unless it sets one");
  app.add_option("--csv", csv_path,
                 "one row per processed scan (cli.md's columns, then the height's status, source and sigma, the "
                 "gate's pillars, tracker state and fly-through waypoint gate_waypoint_n/e/d, the navigation's "
                 "position)");
  app.add_option("--final", final_path, "state at the end (JSON)");
  app.add_option("--ply", ply_path, "classified point cloud (PLY)");
  app.add_option("--candidates", candidates_path,
                 "the paper scorer's gate candidates of every scan, best first (CSV: t_s,scan,rank,left_id,right_id,hits,"
                 "left_n,left_e,right_n,right_e)");
  app.add_option("--stream", stream_path,
                 "every processed scan as one JSON line: ranges, pose, height, plane, classified points, boxes, gate, "
                 "counters (what slant-export reads)");
  app.add_flag("--realtime", realtime, "replay at the recorded pace");
  if (const auto rc = slant::parse_command_line(app, argc, argv)) return *rc;

  slant::slog::Reader reader;
  const slant::slog::OpenStatus opened = reader.open(log_path);
  if (!opened.ok) {
    std::fprintf(stderr, "slant-replay: %s\n", opened.message.c_str());
    return 1;
  }
  slant::Config config;
  try {
    slant::load_config_for_recording(reader.meta(), log_path, config_path, config);
  } catch (const slant::ConfigError& e) {
    std::fprintf(stderr, "slant-replay: %s\n", e.what());
    return 1;
  }

  std::FILE* csv = nullptr;
  if (!csv_path.empty()) {
    csv = std::fopen(csv_path.c_str(), "wb");
    if (!csv) {
      std::fprintf(stderr, "slant-replay: %s: cannot create the CSV file\n", csv_path.c_str());
      return 1;
    }
    std::fprintf(csv, "t_s,scan,height_m,height_valid,ground_points,obstacle_points,boxes,gate_found,gate_n,gate_e,"
                      "gate_width_m,gate_hits,height_status,gate_candidates,gate_left_n,gate_left_e,gate_right_n,"
                      "gate_right_e,scan_median_m,nav_n,nav_e,nav_d,height_source,height_sigma_m,tracker_state,gate_method,"
                      "gate_waypoint_n,gate_waypoint_e,gate_waypoint_d\n");
  }
  std::FILE* candidates = nullptr;
  if (!candidates_path.empty()) {
    candidates = std::fopen(candidates_path.c_str(), "wb");
    if (!candidates) {
      std::fprintf(stderr, "slant-replay: %s: cannot create the candidates file\n", candidates_path.c_str());
      return 1;
    }
    std::fprintf(candidates, "t_s,scan,rank,left_id,right_id,hits,left_n,left_e,right_n,right_e\n");
  }
  std::FILE* stream = nullptr;
  if (!stream_path.empty()) {
    stream = std::fopen(stream_path.c_str(), "wb");
    if (!stream) {
      std::fprintf(stderr, "slant-replay: %s: cannot create the stream file\n", stream_path.c_str());
      return 1;
    }
    write_stream_header(stream, config, log_path);
  }
  PlyWriter ply;
  if (!ply_path.empty() && !ply.open(ply_path)) {
    std::fprintf(stderr, "slant-replay: %s: cannot create the PLY file\n", ply_path.c_str());
    return 1;
  }

  std::uint64_t valid_heights = 0;
  double first_gate_t = -1.0;
  std::uint64_t scan_errors_reported = 0;
  slant::OnboardChain chain(
      config,
      [&](const ScanResult& r, const slant::Scan& scan, std::int64_t t_arrival_ns) {
        const double t_s = static_cast<double>(t_arrival_ns) * 1e-9;
        if (r.height.valid()) ++valid_heights;
        const slant::ReportedGate g = slant::reported_gate(r, config.pipeline.gate_method);
        if (g.found && first_gate_t < 0) first_gate_t = t_s;
        if (csv) {
          std::fprintf(csv, "%.6f,%" PRId64 ",", t_s, r.scan_index - 1);
          if (r.height.valid()) std::fprintf(csv, "%.4f", r.height.height_m);
          std::fprintf(csv, ",%d,%d,%d,%d,%d,", r.height.valid() ? 1 : 0, r.ground_points, r.obstacle_points,
                       chain.pipeline().boxes().size(), g.found ? 1 : 0);
          if (g.found) {
            std::fprintf(csv, "%.4f,%.4f,%.4f,%d", g.center_ned.x(), g.center_ned.y(), g.width_m, g.hits);
          } else {
            std::fprintf(csv, ",,,");
          }
          std::fprintf(csv, ",%s,%d,", slant::to_string(r.height.status), g.candidates);
          if (g.found) {
            std::fprintf(csv, "%.4f,%.4f,%.4f,%.4f", g.left_ned.x(), g.left_ned.y(), g.right_ned.x(), g.right_ned.y());
          } else {
            std::fprintf(csv, ",,,");
          }
          std::fprintf(csv, ",");
          if (r.height.valid()) std::fprintf(csv, "%.4f", r.height.scan_median_m);
          if (r.pose_status == slant::PoseStatus::kOk) {
            std::fprintf(csv, ",%.4f,%.4f,%.4f", r.pose.p_ned.x(), r.pose.p_ned.y(), r.pose.p_ned.z());
          } else {
            std::fprintf(csv, ",,,");
          }
          std::fprintf(csv, ",%s,%.4f,%s,%s", slant::to_string(r.height.source), r.height.sigma_m,
                       slant::to_string(r.tracked.state), slant::to_string(config.pipeline.gate_method));
          if (g.found) {
            std::fprintf(csv, ",%.4f,%.4f,%.4f\n", g.waypoint_ned.x(), g.waypoint_ned.y(), g.waypoint_ned.z());
          } else {
            std::fprintf(csv, ",,,\n");
          }
        }
        if (candidates) {
          for (int k = 0; k < r.gate.n_listed; ++k) {
            const slant::GateCandidate& c = r.gate.listed[static_cast<std::size_t>(k)];
            std::fprintf(candidates, "%.6f,%" PRId64 ",%d,%u,%u,%d,%.4f,%.4f,%.4f,%.4f\n", t_s, r.scan_index - 1, k,
                         c.left_id, c.right_id, c.hits, c.left_ned.x(), c.left_ned.y(), c.right_ned.x(),
                         c.right_ned.y());
          }
        }
        if (stream) {
          write_stream_scan(stream, r, scan, t_arrival_ns, chain, config.pipeline.gate_method,
                            reader.counters().damaged_regions);
        }
        ply.add(r);
      },
      [&](const slant::hokuyo::ScipError& e) {
        if (!e.rejected) return;
        if (++scan_errors_reported <= 20) {
          std::fprintf(stderr, "slant-replay: %s: scanner stream byte %" PRIu64 ": %s reply rejected: %.*s\n",
                       log_path.c_str(), e.offset, std::string(slant::hokuyo::command_name(e.command)).c_str(),
                       static_cast<int>(slant::hokuyo::reason_name(e.reason).size()),
                       slant::hokuyo::reason_name(e.reason).data());
        }
      });

  slant::slog::Record rec;
  const auto wall_start = std::chrono::steady_clock::now();
  std::int64_t first_t = INT64_MIN;
  std::size_t damage_reported = 0;
  while (reader.next(rec)) {
    for (; damage_reported < reader.damage().size(); ++damage_reported) {
      std::fprintf(stderr, "slant-replay: %s\n", slant::slog::describe(reader.damage()[damage_reported], log_path).c_str());
    }
    if (realtime) {
      if (first_t == INT64_MIN) first_t = rec.t_ns;
      std::this_thread::sleep_until(wall_start + std::chrono::nanoseconds(rec.t_ns - first_t));
    }
    switch (rec.channel) {
      case slant::slog::Channel::kScannerRx:
        chain.scanner_bytes(rec.payload.data(), rec.payload.size(), rec.t_ns);
        break;
      case slant::slog::Channel::kNavRx:
        chain.nav_datagram(rec.payload.data(), rec.payload.size(), rec.t_ns);
        break;
      default:
        break;
    }
  }
  for (; damage_reported < reader.damage().size(); ++damage_reported) {
    std::fprintf(stderr, "slant-replay: %s\n", slant::slog::describe(reader.damage()[damage_reported], log_path).c_str());
  }

  bool ok = true;
  if (csv && std::fclose(csv) != 0) ok = false;
  if (candidates && std::fclose(candidates) != 0) ok = false;
  if (stream && std::fclose(stream) != 0) ok = false;
  if (!ply.close()) ok = false;
  if (!final_path.empty() && !write_final(final_path, chain, config.pipeline.gate_method)) ok = false;

  const auto& pc = chain.parser().counters();
  const auto& nc = chain.nav_decoder().counters();
  std::printf("%s: %" PRIu64 " scans processed (%" PRIu64 " rejected by the SCIP parser, %" PRIu64
              " without navigation), %" PRIu64 " valid heights; %" PRIu64 " navigation samples from %" PRIu64
              " datagrams (%" PRIu64 " dropped); %" PRIu64 " damaged records skipped",
              log_path.c_str(), chain.counters().scans_processed, pc.scans_rejected,
              chain.counters().scans_without_nav, valid_heights, chain.counters().nav_samples, nc.datagrams,
              nc.total_dropped(), reader.counters().damaged_regions);
  if (!reader.damage().empty()) {
    std::printf(" (at byte");
    for (std::size_t i = 0; i < reader.damage().size() && i < 10; ++i) std::printf(" %" PRIu64, reader.damage()[i].offset);
    std::printf("%s)", reader.damage().size() > 10 ? " ..." : "");
  }
  if (first_gate_t >= 0) std::printf("; first gate at t=%.3f s", first_gate_t);
  else std::printf("; no gate found");
  std::printf(".\n");
  if (!ok) {
    std::fprintf(stderr, "slant-replay: writing the outputs failed\n");
    return 1;
  }
  return 0;
}
