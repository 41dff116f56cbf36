#include "slant/config_file.hpp"

#include <cmath>
#include <set>
#include <sstream>

#include <toml++/toml.h>

namespace slant {

namespace {

std::string where(const std::string& file, const toml::node& node) {
  std::ostringstream s;
  s << file;
  if (node.source().begin.line > 0) s << ":" << node.source().begin.line;
  return s.str();
}

// Reads the keys of one table, remembers which were known, and complains
// about the rest. Every error names the file, the line and the full key.
class Section {
 public:
  Section(const toml::table& table, std::string prefix, const std::string& file)
      : table_(table), prefix_(std::move(prefix)), file_(file) {}

  [[noreturn]] void fail(const toml::node& node, const std::string& key, const std::string& why) const {
    throw ConfigError(where(file_, node) + ": key '" + prefix_ + key + "': " + why);
  }

  const toml::node* find(const char* key) {
    known_.insert(key);
    return table_.get(key);
  }

  void number(const char* key, double& out, double lo, double hi) {
    if (const toml::node* n = find(key)) {
      const auto v = n->value<double>();
      if (!v || !(n->is_number())) fail(*n, key, "expected a number");
      if (!std::isfinite(*v) || *v < lo || *v > hi) fail(*n, key, "must be within [" + fmt(lo) + ", " + fmt(hi) + "]");
      out = *v;
    }
  }
  void integer(const char* key, int& out, long lo, long hi) {
    if (const toml::node* n = find(key)) {
      const auto v = n->value_exact<std::int64_t>();
      if (!v) fail(*n, key, "expected an integer");
      if (*v < lo || *v > hi) fail(*n, key, "must be within [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      out = static_cast<int>(*v);
    }
  }
  void boolean(const char* key, bool& out) {
    if (const toml::node* n = find(key)) {
      const auto v = n->value_exact<bool>();
      if (!v) fail(*n, key, "expected true or false");
      out = *v;
    }
  }
  void string(const char* key, std::string& out) {
    if (const toml::node* n = find(key)) {
      const auto v = n->value_exact<std::string>();
      if (!v) fail(*n, key, "expected a string");
      out = *v;
    }
  }
  void vector3(const char* key, Eigen::Vector3d& out) { numbers(key, out.data(), 3); }
  void numbers(const char* key, double* out, std::size_t count) {
    if (const toml::node* n = find(key)) {
      const std::string want = "expected an array of " + std::to_string(count) + " numbers";
      const toml::array* a = n->as_array();
      if (!a || a->size() != count) fail(*n, key, want);
      for (std::size_t i = 0; i < count; ++i) {
        const auto v = (*a)[i].value<double>();
        if (!v || !(*a)[i].is_number() || !std::isfinite(*v)) fail(*n, key, want);
        out[i] = *v;
      }
    }
  }
  // One [a, b] pair of integers within [lo, hi], a <= b.
  void step_range(const char* key, int& a, int& b, long lo, long hi) {
    if (const toml::node* n = find(key)) {
      const toml::array* p = n->as_array();
      std::optional<std::int64_t> x, y;
      if (p && p->size() == 2) {
        x = (*p)[0].value_exact<std::int64_t>();
        y = (*p)[1].value_exact<std::int64_t>();
      }
      if (!x || !y || *x < lo || *y > hi || *x > *y)
        fail(*n, key, "expected [first, last] integers with " + std::to_string(lo) + " <= first <= last <= " + std::to_string(hi));
      a = static_cast<int>(*x);
      b = static_cast<int>(*y);
    }
  }
  // An array of [a, b] integer pairs.
  template <typename F>
  void pairs(const char* key, F&& each) {
    if (const toml::node* n = find(key)) {
      const toml::array* a = n->as_array();
      if (!a) fail(*n, key, "expected an array of [a, b] pairs");
      for (const toml::node& item : *a) {
        const toml::array* p = item.as_array();
        std::optional<std::int64_t> x, y;
        if (p && p->size() == 2) {
          x = (*p)[0].value_exact<std::int64_t>();
          y = (*p)[1].value_exact<std::int64_t>();
        }
        if (!x || !y) fail(item, key, "expected an array of [a, b] integer pairs");
        each(item, *x, *y);
      }
    }
  }
  void finish() const {
    for (const auto& [k, v] : table_) {
      const std::string name(k.str());
      if (!known_.count(name)) fail(v, name, "unknown key");
    }
  }

 private:
  static std::string fmt(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  }
  const toml::table& table_;
  std::string prefix_;
  const std::string& file_;
  std::set<std::string> known_;
};

toml::table parse(std::string_view text, const std::string& name) {
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << name << ":" << e.source().begin.line << ":" << e.source().begin.column << ": " << e.description();
    throw ConfigError(s.str());
  }
}

const toml::table* sub_table(const toml::table& root, const char* key, const std::string& file) {
  const toml::node* n = root.get(key);
  if (!n) return nullptr;
  if (!n->is_table()) throw ConfigError(where(file, *n) + ": key '" + key + "': expected a table [" + key + "]");
  return n->as_table();
}

void read_mount(Section& s, Mount& m, SelfHitMask* self_hit) {
  double kappa_deg = m.kappa_rad * kRadToDeg;
  double roll_deg = m.roll_rad * kRadToDeg;
  s.number("kappa_deg", kappa_deg, 0.1, 89.9);
  s.number("roll_deg", roll_deg, -45.0, 45.0);
  m.kappa_rad = kappa_deg * kDegToRad;
  m.roll_rad = roll_deg * kDegToRad;
  s.vector3("lever_arm_m", m.lever_arm_body);
  s.boolean("upside_down", m.upside_down);
  s.step_range("mirror_steps", m.mirror.first_step, m.mirror.last_step, 0, kMaxSteps - 1);
  s.number("mirror_range_m", m.mirror.range_m, 0.0, 1.0);
  double tilt_deg[2] = {m.mirror.tilt_forward_rad * kRadToDeg, m.mirror.tilt_right_rad * kRadToDeg};
  s.numbers("mirror_tilt_deg", tilt_deg, 2);
  for (double t : tilt_deg)
    if (std::abs(t) > 45.0) s.fail(*s.find("mirror_tilt_deg"), "mirror_tilt_deg", "each tilt must be within [-45, 45] deg");
  m.mirror.tilt_forward_rad = tilt_deg[0] * kDegToRad;
  m.mirror.tilt_right_rad = tilt_deg[1] * kDegToRad;
  if (self_hit == nullptr) return;
  s.number("self_hit_min_range_m", self_hit->min_range_m, 0.0, 5.0);
  int n = 0;
  s.pairs("self_hit_steps", [&](const toml::node& item, std::int64_t a, std::int64_t b) {
    if (a < 0 || b > 1080 || a > b) s.fail(item, "self_hit_steps", "each [first, last] must satisfy 0 <= first <= last <= 1080");
    if (n >= SelfHitMask::kMaxIntervals) s.fail(item, "self_hit_steps", "at most 8 intervals");
    self_hit->step_intervals[static_cast<std::size_t>(n++)] = {static_cast<int>(a), static_cast<int>(b)};
  });
  if (s.find("self_hit_steps")) self_hit->n_intervals = n;
}

}  // namespace

void apply_config(std::string_view text, const std::string& name, Config& c) {
  const toml::table root = parse(text, name);
  static const std::set<std::string> kTables = {"mount", "scanner", "links", "height", "terrain", "ground",
                                                "boxes", "gate", "pipeline", "prefilter", "recording", "realtime"};
  for (const auto& [k, v] : root) {
    if (!kTables.count(std::string(k.str()))) {
      throw ConfigError(where(name, v) + ": key '" + std::string(k.str()) + "': unknown key (tables: mount, scanner, links, height, terrain, ground, boxes, gate, pipeline, prefilter, recording, realtime)");
    }
  }
  PipelineConfig& p = c.pipeline;
  if (const toml::table* t = sub_table(root, "mount", name)) {
    Section s(*t, "mount.", name);
    read_mount(s, p.mount, &p.self_hit);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "scanner", name)) {
    Section s(*t, "scanner.", name);
    s.string("serial", c.scanner.serial_device);
    s.string("tcp", c.scanner.tcp_address);
    s.boolean("intensity", c.scanner.intensity);
    s.string("timestamp_at", c.scanner.timestamp_at);
    if (c.scanner.timestamp_at != "step0" && c.scanner.timestamp_at != "rear") {
      s.fail(*t->get("timestamp_at"), "timestamp_at", "must be \"step0\" or \"rear\"");
    }
    s.number("transfer_delay_ms", c.scanner.transfer_delay_ms, 0.0, 100.0);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "links", name)) {
    Section s(*t, "links.", name);
    s.string("nav_udp", c.links.nav_udp);
    s.string("out_udp", c.links.out_udp);
    s.integer("sysid", c.links.sysid, 1, 255);
    s.integer("compid", c.links.compid, 1, 255);
    if (s.find("nav_sources")) c.links.nav_sources.clear();
    s.pairs("nav_sources", [&](const toml::node& item, std::int64_t sys, std::int64_t comp) {
      if (sys < 1 || sys > 255 || comp < 0 || comp > 255) s.fail(item, "nav_sources", "each [sysid, compid] must be within [1..255, 0..255] (compid 0: any)");
      c.links.nav_sources.push_back(NavSource{static_cast<int>(sys), static_cast<int>(comp)});
    });
    s.string("nav_source_address", c.links.nav_source_address);
    s.number("nav_timeout_s", c.links.nav_timeout_s, 0.01, 10.0);
    s.string("signing_key", c.links.signing_key_hex);
    if (!c.links.signing_key_hex.empty() &&
        (c.links.signing_key_hex.size() != 64 || c.links.signing_key_hex.find_first_not_of("0123456789abcdefABCDEF") != std::string::npos)) {
      s.fail(*t->get("signing_key"), "signing_key", "must be 64 hex characters (a 32-byte key)");
    }
    s.boolean("mavlink1", c.links.mavlink1);
    s.string("autopilot", c.links.autopilot);
    s.number("autopilot_rate_hz", c.links.autopilot_rate_hz, 1.0, 500.0);
    s.boolean("autopilot_copy_to_out_udp", c.links.autopilot_copy_to_out_udp);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "height", name)) {
    Section s(*t, "height.", name);
    s.integer("window", p.height.window, 1, 64);
    s.integer("min_ground_rays", p.height.min_ground_rays, 1, 1081);
    s.number("max_tilt_deg", p.height.max_tilt_deg, 0.0, 90.0);
    s.number("max_ray_angle_deg", p.height.max_ray_angle_deg, 0.0, 90.0);
    s.number("max_gap_s", p.height.max_gap_s, 0.0, 60.0);
    std::string method = to_string(p.height_method);
    s.string("method", method);
    if (method == "paper") {
      p.height_method = HeightMethod::kPaper;
    } else if (method == "terrain") {
      p.height_method = HeightMethod::kTerrain;
    } else {
      s.fail(*t->get("method"), "method", "must be \"paper\" or \"terrain\"");
    }
    s.number("scan_sigma_m", p.scan_height_sigma_m, 0.001, 10.0);
    s.number("slope_prior_deg", p.slope_prior_deg, 0.0, 45.0);
    s.number("level_prior_deg", p.level_prior_deg, 0.0, 45.0);
    s.number("level_prior_share", p.level_prior_share, 0.0, 1.0);
    s.number("unseen_ground_sigma_m", p.unseen_ground_sigma_m, 0.0, 10.0);
    s.number("level_run_min_m", p.level_run_min_m, 0.1, 100.0);
    s.number("attitude_bias_sigma_deg", p.attitude_bias_sigma_deg, 0.0, 10.0);
    s.number("range_sigma_m", p.range_sigma_m, 0.0, 1.0);
    s.number("filter_terrain_sigma", p.height_filter.terrain_sigma, 0.0, 100.0);
    s.number("filter_velocity_sigma_mps", p.height_filter.velocity_sigma_mps, 0.0, 100.0);
    s.number("filter_gate_sigmas", p.height_filter.gate_sigmas, 0.5, 100.0);
    s.number("filter_gate_min_m", p.height_filter.gate_min_m, 0.0, 100.0);
    s.integer("filter_glitch_reset_count", p.height_filter.glitch_reset_count, 1, 1000);
    s.number("filter_max_gap_s", p.height_filter.max_gap_s, 0.0, 60.0);
    s.number("filter_max_sigma_m", p.height_filter.max_sigma_m, 0.001, 100.0);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "terrain", name)) {
    Section s(*t, "terrain.", name);
    s.number("cell_m", p.terrain.cell_m, 0.05, 10.0);
    s.integer("cells_per_side", p.terrain.cells_per_side, 8, 4096);
    s.number("query_radius_m", p.terrain.query_radius_m, 0.1, 50.0);
    s.integer("min_cells", p.terrain.min_cells, 1, 100000);
    s.integer("min_points_per_cell", p.terrain.min_points_per_cell, 1, 100000);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "ground", name)) {
    Section s(*t, "ground.", name);
    s.number("lift_m", p.ground.lift_m, 0.0, 5.0);
    s.integer("min_scans", p.ground.min_scans, 2, GroundSeparator::kHistory);
    s.number("min_travel_m", p.ground.min_travel_m, 0.0, 100.0);
    s.number("min_support_extent_m", p.ground.min_support_extent_m, 0.0, 100.0);
    s.integer("min_points", p.ground.min_points, 3, 1081);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "boxes", name)) {
    Section s(*t, "boxes.", name);
    s.number("growing_m", p.boxes.growing_m, 0.0, 5.0);
    s.number("combining_m", p.boxes.combining_m, 0.0, 5.0);
    s.number("retire_distance_m", p.boxes.retire_distance_m, 1.0, 1000.0);
    s.integer("capacity", p.boxes.capacity, 16, 1 << 16);
    s.number("cell_m", p.boxes.cell_m, 0.1, 100.0);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "gate", name)) {
    Section s(*t, "gate.", name);
    s.number("distance_m", p.gate.distance_m, 0.1, 1000.0);
    s.number("tolerance", p.gate.tolerance, 0.0, 1.0);
    s.integer("min_hits", p.gate.min_hits, 0, 1 << 20);
    std::string method = to_string(p.gate_method);
    s.string("method", method);
    if (method == "paper") {
      p.gate_method = GateMethod::kPaper;
    } else if (method == "tracker") {
      p.gate_method = GateMethod::kTracker;
    } else {
      s.fail(*t->get("method"), "method", "must be \"paper\" or \"tracker\"");
    }
    // The tracker shares the pillar spacing with the paper's scorer.
    GateTrackerConfig& g = p.gate_tracker;
    g.distance_m = p.gate.distance_m;
    g.tolerance = p.gate.tolerance;
    s.number("pillar_width_m", g.pillar_width_m, 0.0, 10.0);
    s.number("max_footprint_m", g.max_footprint_m, 0.01, 100.0);
    s.number("max_base_m", g.max_base_m, 0.0, 100.0);
    s.number("min_core_extent_m", g.min_core_extent_m, 0.0, 100.0);
    s.number("min_core_lift_m", g.min_core_lift_m, 0.0, 100.0);
    s.integer("min_core_hits", g.min_core_hits, 1, 1 << 20);
    s.integer("min_core_scans", g.min_core_scans, 1, 1 << 20);
    s.integer("max_scans_unseen", g.max_scans_unseen, 0, 1 << 20);
    s.number("max_facing_deg", g.max_facing_deg, 0.0, 90.0);
    s.integer("max_scans_lost", g.max_scans_lost, 0, 1 << 20);
    s.number("hold_near_m", g.hold_near_m, 0.0, 1000.0);
    s.number("max_path_offset_m", g.max_path_offset_m, 0.0, 1000.0);
    s.integer("confirm_scans", g.confirm_scans, 1, 10000);
    s.number("match_m", g.match_m, 0.01, 100.0);
    s.number("passage_height_m", g.passage_height_m, 0.0, 1000.0);
    s.number("passed_hold_s", g.passed_hold_s, 0.0, 3600.0);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "pipeline", name)) {
    Section s(*t, "pipeline.", name);
    s.boolean("deskew", p.deskew);
    s.boolean("sweep_motion", p.sweep_motion);
    s.number("max_range_m", p.max_range_m, 0.1, 1000.0);
    // Beyond 100 ms the lookup would leave the navigation's own gap bound.
    s.number("nav_time_offset_ms", p.nav_time_offset_ms, -100.0, 100.0);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "prefilter", name)) {
    Section s(*t, "prefilter.", name);
    ScanFilterConfig& f = p.prefilter;
    s.boolean("enabled", f.enabled);
    s.number("veil_max_angle_deg", f.veil_max_angle_deg, 0.0, 89.0);
    s.number("spurious_min_jump_m", f.spurious_min_jump_m, 0.0, 100.0);
    s.number("spurious_min_jump_rel", f.spurious_min_jump_rel, 0.0, 10.0);
    s.integer("confirm_window_steps", f.confirm_window_steps, 0, 64);
    s.number("confirm_range_m", f.confirm_range_m, 0.0, 100.0);
    s.number("confirm_range_rel", f.confirm_range_rel, 0.0, 1.0);
    s.integer("history_scans", f.history_scans, 0, ScanFilter::kMaxHistory);
    s.number("moving_min_range_m", f.moving_min_range_m, 0.0, 100.0);
    s.integer("moving_history_scans", f.moving_history_scans, 0, ScanFilter::kMaxHistory);
    s.integer("confirm_drift_steps", f.confirm_drift_steps, 0, 16);
    s.number("confirm_closing_rel", f.confirm_closing_rel, 0.0, 1.0);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "recording", name)) {
    Section s(*t, "recording.", name);
    s.string("path", c.recording.path);
    s.number("fsync_interval_s", c.recording.fsync_interval_s, 0.01, 60.0);
    s.integer("queue_records", c.recording.queue_records, 16, 1 << 20);
    s.finish();
  }
  if (const toml::table* t = sub_table(root, "realtime", name)) {
    Section s(*t, "realtime.", name);
    s.number("rate_hz", c.realtime.rate_hz, 1.0, 1000.0);
    s.integer("fifo_priority", c.realtime.fifo_priority, 0, 99);
    s.boolean("lock_memory", c.realtime.lock_memory);
    s.integer("cpu", c.realtime.cpu, -1, 1023);
    s.finish();
  }
}

Config load_config(const std::string& path) {
  toml::table probe;
  std::string text;
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw ConfigError(path + ": cannot open the configuration file");
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
    std::fclose(f);
  }
  Config c;
  apply_config(text, path, c);
  return c;
}

void apply_recording_meta(std::string_view meta_toml, const std::string& name, Mount& mount) {
  const toml::table root = parse(meta_toml, name + " (meta)");
  if (const toml::table* t = sub_table(root, "mount", name)) {
    Section s(*t, "mount.", name);
    read_mount(s, mount, nullptr);  // other keys: ignored, as slog.md asks of readers
  }
}

bool load_config_for_recording(std::string_view meta_toml, const std::string& recording_name,
                               const std::string& config_path, Config& config) {
  config = Config{};
  apply_recording_meta(meta_toml, recording_name, config.pipeline.mount);
  if (config_path.empty()) return false;
  const Mount recorded = config.pipeline.mount;
  config = load_config(config_path);
  const Mount defaults;
  const Mount& m = config.pipeline.mount;
  if (m.kappa_rad == defaults.kappa_rad && m.roll_rad == defaults.roll_rad &&
      m.lever_arm_body == defaults.lever_arm_body && m.upside_down == defaults.upside_down &&
      m.mirror == defaults.mirror) {
    config.pipeline.mount = recorded;  // the file says nothing of the mount: the recording knows it
    return false;
  }
  return true;
}

std::string to_toml(const Config& c) {
  const PipelineConfig& p = c.pipeline;
  std::ostringstream o;
  o.precision(10);
  const auto str = [](const std::string& s) { return toml::value<std::string>(s); };
  o << "[mount]\n"
    << "kappa_deg = " << p.mount.kappa_rad * kRadToDeg << "\n"
    << "roll_deg = " << p.mount.roll_rad * kRadToDeg << "\n"
    << "lever_arm_m = [" << p.mount.lever_arm_body.x() << ", " << p.mount.lever_arm_body.y() << ", "
    << p.mount.lever_arm_body.z() << "]\n"
    << "upside_down = " << (p.mount.upside_down ? "true" : "false") << "\n";
  if (p.mount.mirror.present())
    o << "mirror_steps = [" << p.mount.mirror.first_step << ", " << p.mount.mirror.last_step << "]\n"
      << "mirror_range_m = " << p.mount.mirror.range_m << "\n"
      << "mirror_tilt_deg = [" << p.mount.mirror.tilt_forward_rad * kRadToDeg << ", "
      << p.mount.mirror.tilt_right_rad * kRadToDeg << "]\n";
  o
    << "self_hit_min_range_m = " << p.self_hit.min_range_m << "\n"
    << "self_hit_steps = [";
  for (int i = 0; i < p.self_hit.n_intervals; ++i) {
    const auto& iv = p.self_hit.step_intervals[static_cast<std::size_t>(i)];
    o << (i ? ", " : "") << "[" << iv[0] << ", " << iv[1] << "]";
  }
  o << "]\n\n[scanner]\n"
    << "serial = " << str(c.scanner.serial_device) << "\n"
    << "tcp = " << str(c.scanner.tcp_address) << "\n"
    << "intensity = " << (c.scanner.intensity ? "true" : "false") << "\n"
    << "timestamp_at = " << str(c.scanner.timestamp_at) << "\n"
    << "transfer_delay_ms = " << c.scanner.transfer_delay_ms << "\n"
    << "\n[links]\n"
    << "nav_udp = " << str(c.links.nav_udp) << "\n"
    << "out_udp = " << str(c.links.out_udp) << "\n"
    << "sysid = " << c.links.sysid << "\n"
    << "compid = " << c.links.compid << "\n"
    << "nav_sources = [";
  for (std::size_t i = 0; i < c.links.nav_sources.size(); ++i) {
    o << (i ? ", " : "") << "[" << c.links.nav_sources[i].sysid << ", " << c.links.nav_sources[i].compid << "]";
  }
  o << "]\n"
    << "nav_source_address = " << str(c.links.nav_source_address) << "\n"
    << "nav_timeout_s = " << c.links.nav_timeout_s << "\n"
    << "signing_key = " << str(c.links.signing_key_hex) << "\n"
    << "mavlink1 = " << (c.links.mavlink1 ? "true" : "false") << "\n"
    << "autopilot = " << str(c.links.autopilot) << "\n"
    << "autopilot_rate_hz = " << c.links.autopilot_rate_hz << "\n"
    << "autopilot_copy_to_out_udp = " << (c.links.autopilot_copy_to_out_udp ? "true" : "false") << "\n"
    << "\n[height]\n"
    << "window = " << p.height.window << "\n"
    << "min_ground_rays = " << p.height.min_ground_rays << "\n"
    << "max_tilt_deg = " << p.height.max_tilt_deg << "\n"
    << "max_ray_angle_deg = " << p.height.max_ray_angle_deg << "\n"
    << "max_gap_s = " << p.height.max_gap_s << "\n"
    << "method = " << str(to_string(p.height_method)) << "\n"
    << "scan_sigma_m = " << p.scan_height_sigma_m << "\n"
    << "slope_prior_deg = " << p.slope_prior_deg << "\n"
    << "level_prior_deg = " << p.level_prior_deg << "\n"
    << "level_prior_share = " << p.level_prior_share << "\n"
    << "unseen_ground_sigma_m = " << p.unseen_ground_sigma_m << "\n"
    << "level_run_min_m = " << p.level_run_min_m << "\n"
    << "attitude_bias_sigma_deg = " << p.attitude_bias_sigma_deg << "\n"
    << "range_sigma_m = " << p.range_sigma_m << "\n"
    << "filter_terrain_sigma = " << p.height_filter.terrain_sigma << "\n"
    << "filter_velocity_sigma_mps = " << p.height_filter.velocity_sigma_mps << "\n"
    << "filter_gate_sigmas = " << p.height_filter.gate_sigmas << "\n"
    << "filter_gate_min_m = " << p.height_filter.gate_min_m << "\n"
    << "filter_glitch_reset_count = " << p.height_filter.glitch_reset_count << "\n"
    << "filter_max_gap_s = " << p.height_filter.max_gap_s << "\n"
    << "filter_max_sigma_m = " << p.height_filter.max_sigma_m << "\n"
    << "\n[terrain]\n"
    << "cell_m = " << p.terrain.cell_m << "\n"
    << "cells_per_side = " << p.terrain.cells_per_side << "\n"
    << "query_radius_m = " << p.terrain.query_radius_m << "\n"
    << "min_cells = " << p.terrain.min_cells << "\n"
    << "min_points_per_cell = " << p.terrain.min_points_per_cell << "\n"
    << "\n[ground]\n"
    << "lift_m = " << p.ground.lift_m << "\n"
    << "min_scans = " << p.ground.min_scans << "\n"
    << "min_travel_m = " << p.ground.min_travel_m << "\n"
    << "min_support_extent_m = " << p.ground.min_support_extent_m << "\n"
    << "min_points = " << p.ground.min_points << "\n"
    << "\n[boxes]\n"
    << "growing_m = " << p.boxes.growing_m << "\n"
    << "combining_m = " << p.boxes.combining_m << "\n"
    << "retire_distance_m = " << p.boxes.retire_distance_m << "\n"
    << "capacity = " << p.boxes.capacity << "\n"
    << "cell_m = " << p.boxes.cell_m << "\n"
    << "\n[gate]\n"
    << "distance_m = " << p.gate.distance_m << "\n"
    << "tolerance = " << p.gate.tolerance << "\n"
    << "min_hits = " << p.gate.min_hits << "\n"
    << "method = " << str(to_string(p.gate_method)) << "\n"
    << "pillar_width_m = " << p.gate_tracker.pillar_width_m << "\n"
    << "max_footprint_m = " << p.gate_tracker.max_footprint_m << "\n"
    << "max_base_m = " << p.gate_tracker.max_base_m << "\n"
    << "min_core_extent_m = " << p.gate_tracker.min_core_extent_m << "\n"
    << "min_core_lift_m = " << p.gate_tracker.min_core_lift_m << "\n"
    << "min_core_hits = " << p.gate_tracker.min_core_hits << "\n"
    << "min_core_scans = " << p.gate_tracker.min_core_scans << "\n"
    << "max_scans_unseen = " << p.gate_tracker.max_scans_unseen << "\n"
    << "max_facing_deg = " << p.gate_tracker.max_facing_deg << "\n"
    << "max_scans_lost = " << p.gate_tracker.max_scans_lost << "\n"
    << "hold_near_m = " << p.gate_tracker.hold_near_m << "\n"
    << "max_path_offset_m = " << p.gate_tracker.max_path_offset_m << "\n"
    << "confirm_scans = " << p.gate_tracker.confirm_scans << "\n"
    << "match_m = " << p.gate_tracker.match_m << "\n"
    << "passage_height_m = " << p.gate_tracker.passage_height_m << "\n"
    << "passed_hold_s = " << p.gate_tracker.passed_hold_s << "\n"
    << "\n[pipeline]\n"
    << "deskew = " << (p.deskew ? "true" : "false") << "\n"
    << "sweep_motion = " << (p.sweep_motion ? "true" : "false") << "\n"
    << "max_range_m = " << p.max_range_m << "\n"
    << "nav_time_offset_ms = " << p.nav_time_offset_ms << "\n"
    << "\n[prefilter]\n"
    << "enabled = " << (p.prefilter.enabled ? "true" : "false") << "\n"
    << "veil_max_angle_deg = " << p.prefilter.veil_max_angle_deg << "\n"
    << "spurious_min_jump_m = " << p.prefilter.spurious_min_jump_m << "\n"
    << "spurious_min_jump_rel = " << p.prefilter.spurious_min_jump_rel << "\n"
    << "confirm_window_steps = " << p.prefilter.confirm_window_steps << "\n"
    << "confirm_range_m = " << p.prefilter.confirm_range_m << "\n"
    << "confirm_range_rel = " << p.prefilter.confirm_range_rel << "\n"
    << "history_scans = " << p.prefilter.history_scans << "\n"
    << "moving_min_range_m = " << p.prefilter.moving_min_range_m << "\n"
    << "moving_history_scans = " << p.prefilter.moving_history_scans << "\n"
    << "confirm_drift_steps = " << p.prefilter.confirm_drift_steps << "\n"
    << "confirm_closing_rel = " << p.prefilter.confirm_closing_rel << "\n"
    << "\n[recording]\n"
    << "path = " << str(c.recording.path) << "\n"
    << "fsync_interval_s = " << c.recording.fsync_interval_s << "\n"
    << "queue_records = " << c.recording.queue_records << "\n"
    << "\n[realtime]\n"
    << "rate_hz = " << c.realtime.rate_hz << "\n"
    << "fifo_priority = " << c.realtime.fifo_priority << "\n"
    << "lock_memory = " << (c.realtime.lock_memory ? "true" : "false") << "\n"
    << "cpu = " << c.realtime.cpu << "\n";
  return o.str();
}

}  // namespace slant
