#include "slant/sim/scenario.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <toml++/toml.h>

namespace slant::sim {

namespace {

std::string compose(const std::string& file, const std::string& key, const std::string& why,
                    const std::string& where) {
  std::string msg = file.empty() ? std::string("scenario") : file;
  if (!where.empty()) msg += ":" + where;
  msg += ": ";
  if (!key.empty()) msg += key + ": ";
  msg += why;
  return msg;
}

const char* type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    default: return "nothing";
  }
}

std::string place(const toml::source_region& r) {
  if (r.begin.line == 0) return {};
  return std::to_string(r.begin.line) + ":" + std::to_string(r.begin.column);
}

// Reads typed values out of the TOML tree and remembers where each key was, so
// that the range checks afterwards can point at the line.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& why,
                         const toml::source_region* r) const {
    throw ScenarioError(file_, key, why, r ? place(*r) : std::string());
  }

  void remember(const std::string& key, const toml::node& n) { where_[key] = place(n.source()); }

  std::string where(const std::string& key) const {
    auto it = where_.find(key);
    return it == where_.end() ? std::string() : it->second;
  }

  double number(const toml::node& n, const std::string& key) {
    remember(key, n);
    if (!n.is_number())
      fail(key, std::string("expected a number, got ") + type_name(n), &n.source());
    const double v = *n.value<double>();
    if (!std::isfinite(v)) fail(key, "expected a finite number", &n.source());
    return v;
  }

  std::int64_t integer(const toml::node& n, const std::string& key) {
    remember(key, n);
    if (!n.is_integer())
      fail(key, std::string("expected an integer, got ") + type_name(n), &n.source());
    return n.as_integer()->get();
  }

  int small_integer(const toml::node& n, const std::string& key) {
    const std::int64_t v = integer(n, key);
    if (v < -1000000 || v > 1000000) fail(key, "integer out of range", &n.source());
    return static_cast<int>(v);
  }

  bool boolean(const toml::node& n, const std::string& key) {
    remember(key, n);
    if (!n.is_boolean())
      fail(key, std::string("expected a boolean, got ") + type_name(n), &n.source());
    return n.as_boolean()->get();
  }

  std::string string(const toml::node& n, const std::string& key) {
    remember(key, n);
    if (!n.is_string())
      fail(key, std::string("expected a string, got ") + type_name(n), &n.source());
    return n.as_string()->get();
  }

  template <std::size_t N>
  std::array<double, N> vec(const toml::node& n, const std::string& key) {
    remember(key, n);
    const toml::array* a = n.as_array();
    if (!a || a->size() != N)
      fail(key, "expected an array of " + std::to_string(N) + " numbers", &n.source());
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = number((*a)[i], key + "[" + std::to_string(i) + "]");
    remember(key, n);
    return out;
  }

  std::array<int, 2> int_pair(const toml::node& n, const std::string& key) {
    remember(key, n);
    const toml::array* a = n.as_array();
    if (!a || a->size() != 2) fail(key, "expected an array of 2 integers", &n.source());
    std::array<int, 2> out{small_integer((*a)[0], key + "[0]"), small_integer((*a)[1], key + "[1]")};
    remember(key, n);
    return out;
  }

  const toml::table& table(const toml::node& n, const std::string& key) {
    remember(key, n);
    const toml::table* t = n.as_table();
    if (!t) fail(key, std::string("expected a table, got ") + type_name(n), &n.source());
    return *t;
  }

  // Calls handle(key, node) for each key; a key handle() does not know is an error.
  void each(const toml::table& t, const std::string& prefix,
            const std::function<bool(const std::string&, const toml::node&)>& handle) {
    for (auto&& [k, v] : t) {
      const std::string name(k.str());
      if (!handle(name, v)) fail(prefix + name, "unknown key", &k.source());
    }
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
  std::map<std::string, std::string> where_;
};

void read_ground(Reader& r, const toml::table& t, GroundSpec& g) {
  r.each(t, "ground.", [&](const std::string& k, const toml::node& v) {
    const std::string key = "ground." + k;
    if (k == "slope_deg") g.slope_deg = r.number(v, key);
    else if (k == "slope_dir_deg") g.slope_dir_deg = r.number(v, key);
    else if (k == "roughness_m") g.roughness_m = r.number(v, key);
    else if (k == "reflectivity") g.reflectivity = r.number(v, key);
    else if (k == "grass_height_m") g.grass_height_m = r.number(v, key);
    else if (k == "grass_density_per_m") g.grass_density_per_m = r.number(v, key);
    else if (k == "platform") {
      r.remember(key, v);
      const toml::array* a = v.as_array();
      if (!a || !a->is_array_of_tables()) r.fail(key, "expected [[ground.platform]] tables", &v.source());
      for (std::size_t i = 0; i < a->size(); ++i) {
        PlatformSpec p;
        const std::string prefix = key + "[" + std::to_string(i) + "].";
        r.each(*(*a)[i].as_table(), prefix, [&](const std::string& pk, const toml::node& pv) {
          if (pk == "center") p.center = r.vec<2>(pv, prefix + pk);
          else if (pk == "size") p.size = r.vec<2>(pv, prefix + pk);
          else if (pk == "yaw_deg") p.yaw_deg = r.number(pv, prefix + pk);
          else if (pk == "height_m") p.height_m = r.number(pv, prefix + pk);
          else return false;
          return true;
        });
        g.platforms.push_back(p);
      }
    } else return false;
    return true;
  });
}

void read_sensor(Reader& r, const toml::table& t, SensorSpec& s) {
  r.each(t, "sensor.", [&](const std::string& k, const toml::node& v) {
    const std::string key = "sensor." + k;
    if (k == "rate_hz") s.rate_hz = r.number(v, key);
    else if (k == "first_step") s.first_step = r.small_integer(v, key);
    else if (k == "last_step") s.last_step = r.small_integer(v, key);
    else if (k == "range_sigma_m") s.range_sigma_m = r.number(v, key);
    else if (k == "range_bias_m") s.range_bias_m = r.number(v, key);
    else if (k == "max_range_m") s.max_range_m = r.number(v, key);
    else if (k == "min_range_m") s.min_range_m = r.number(v, key);
    else if (k == "dropout") s.dropout = r.number(v, key);
    else if (k == "clock_drift_ppm") s.clock_drift_ppm = r.number(v, key);
    else if (k == "mixed_pixel_prob") s.mixed_pixel_prob = r.number(v, key);
    else if (k == "beam_width_deg") s.beam_width_deg = r.number(v, key);
    else if (k == "detection_threshold") s.detection_threshold = r.number(v, key);
    else if (k == "spurious_rate") s.spurious_rate = r.number(v, key);
    else if (k == "spurious_max_range_m") s.spurious_max_range_m = r.number(v, key);
    else if (k == "error_code_rate") s.error_code_rate = r.number(v, key);
    else if (k == "usb_jitter_ms") s.usb_jitter_ms = r.number(v, key);
    else if (k == "timestamp_at") {
      const std::string at = r.string(v, key);
      if (at == "step0") s.timestamp_at = TimestampAt::kStep0;
      else if (at == "rear") s.timestamp_at = TimestampAt::kRear;
      else r.fail(key, "expected \"step0\" or \"rear\", got \"" + at + "\"", &v.source());
    } else {
      return false;
    }
    return true;
  });
}

void read_mount(Reader& r, const toml::table& t, MountSpec& m) {
  r.each(t, "mount.", [&](const std::string& k, const toml::node& v) {
    const std::string key = "mount." + k;
    if (k == "kappa_deg") m.kappa_deg = r.number(v, key);
    else if (k == "lever_arm_m") m.lever_arm_m = r.vec<3>(v, key);
    else if (k == "upside_down") m.upside_down = r.boolean(v, key);
    else if (k == "vibration_deg") m.vibration_deg = r.number(v, key);
    else if (k == "vibration_hz") m.vibration_hz = r.number(v, key);
    else if (k == "mirror_steps") m.mirror_steps = r.int_pair(v, key);
    else if (k == "mirror_range_m") m.mirror_range_m = r.number(v, key);
    else if (k == "mirror_tilt_deg") m.mirror_tilt_deg = r.vec<2>(v, key);
    else return false;
    return true;
  });
}

void read_nav(Reader& r, const toml::table& t, NavSpec& n) {
  r.each(t, "nav.", [&](const std::string& k, const toml::node& v) {
    const std::string key = "nav." + k;
    if (k == "rate_hz") n.rate_hz = r.number(v, key);
    else if (k == "attitude_sigma_deg") n.attitude_sigma_deg = r.number(v, key);
    else if (k == "attitude_bias_deg") n.attitude_bias_deg = r.vec<3>(v, key);
    else if (k == "position_sigma_m") n.position_sigma_m = r.number(v, key);
    else if (k == "latency_s") n.latency_s = r.number(v, key);
    else if (k == "attitude_latency_s") n.attitude_latency_s = r.number(v, key);
    else if (k == "time_jitter_ms") n.time_jitter_ms = r.number(v, key);
    else return false;
    return true;
  });
}

void read_flight(Reader& r, const toml::table& t, FlightSpec& f) {
  r.each(t, "flight.", [&](const std::string& k, const toml::node& v) {
    const std::string key = "flight." + k;
    if (k == "speed_mps") f.speed_mps = r.number(v, key);
    else if (k == "pitch_deg") f.pitch_deg = r.number(v, key);
    else if (k == "roll_deg") f.roll_deg = r.number(v, key);
    else if (k == "sway_deg") f.sway_deg = r.number(v, key);
    else if (k == "sway_period_s") f.sway_period_s = r.number(v, key);
    else if (k == "start_hold_s") f.start_hold_s = r.number(v, key);
    else if (k == "hover_yaw_rate_dps") f.hover_yaw_rate_dps = r.number(v, key);
    else if (k == "yaw") {
      r.remember(key, v);
      if (v.is_string()) {
        if (v.as_string()->get() != "path")
          r.fail(key, "expected \"path\" or a heading in degrees, got \"" +
                          v.as_string()->get() + "\"", &v.source());
        f.yaw_along_path = true;
      } else {
        f.yaw_deg = r.number(v, key);
        f.yaw_along_path = false;
      }
    } else if (k == "waypoints") {
      r.remember(key, v);
      const toml::array* a = v.as_array();
      if (!a) r.fail(key, std::string("expected an array of [n, e, d], got ") + type_name(v),
                     &v.source());
      f.waypoints.clear();
      for (std::size_t i = 0; i < a->size(); ++i)
        f.waypoints.push_back(r.vec<3>((*a)[i], key + "[" + std::to_string(i) + "]"));
      r.remember(key, v);
    } else {
      return false;
    }
    return true;
  });
}

ObjectSpec read_object(Reader& r, const toml::table& t, std::size_t index) {
  ObjectSpec o;
  const std::string prefix = "object[" + std::to_string(index) + "].";
  r.remember(prefix.substr(0, prefix.size() - 1), t);
  if (const toml::node* kind = t.get("kind")) {
    const std::string k = r.string(*kind, prefix + "kind");
    if (k == "box") o.kind = ObjectKind::kBox;
    else if (k == "cylinder") o.kind = ObjectKind::kCylinder;
    else if (k == "wire") o.kind = ObjectKind::kWire;
    else r.fail(prefix + "kind", "expected \"box\", \"cylinder\" or \"wire\", got \"" + k + "\"",
                &kind->source());
  }
  // Which keys each kind takes; the others are errors, named as such.
  struct KeyUse {
    const char* key;
    bool box, cylinder, wire;
  };
  static constexpr KeyUse kKeys[] = {
      {"kind", true, true, true},      {"center", true, true, false},
      {"base_m", true, true, false},   {"size", true, false, false},
      {"yaw_deg", true, false, false}, {"radius_m", false, true, true},
      {"height_m", false, true, false}, {"from", false, false, true},
      {"to", false, false, true},      {"reflectivity", true, true, true},
  };
  bool seen_center = false, seen_radius = false, seen_height = false, seen_from = false,
       seen_to = false;
  for (auto&& [key_node, v] : t) {
    const std::string k(key_node.str());
    const std::string key = prefix + k;
    const KeyUse* use = nullptr;
    for (const KeyUse& u : kKeys)
      if (k == u.key) use = &u;
    if (!use) r.fail(key, "unknown key", &key_node.source());
    const bool allowed = o.kind == ObjectKind::kBox        ? use->box
                         : o.kind == ObjectKind::kCylinder ? use->cylinder
                                                           : use->wire;
    if (!allowed) {
      std::string owners;
      if (use->box) owners += "box";
      if (use->cylinder) owners += owners.empty() ? "cylinder" : " or cylinder";
      if (use->wire) owners += owners.empty() ? "wire" : " or wire";
      r.fail(key,
             std::string("key of a ") + owners + ", not of a " + to_string(o.kind) +
                 " (kind = \"" + to_string(o.kind) + "\")",
             &key_node.source());
    }
    if (k == "kind") continue;
    if (k == "center") o.center = r.vec<2>(v, key), seen_center = true;
    else if (k == "base_m") o.base_m = r.number(v, key);
    else if (k == "size") o.size = r.vec<3>(v, key);
    else if (k == "yaw_deg") o.yaw_deg = r.number(v, key);
    else if (k == "radius_m") o.radius_m = r.number(v, key), seen_radius = true;
    else if (k == "height_m") o.height_m = r.number(v, key), seen_height = true;
    else if (k == "from") o.from = r.vec<3>(v, key), seen_from = true;
    else if (k == "to") o.to = r.vec<3>(v, key), seen_to = true;
    else if (k == "reflectivity") o.reflectivity = r.number(v, key);
  }
  const toml::source_region* region = &t.source();
  auto require = [&](bool seen, const char* key) {
    if (!seen)
      r.fail(prefix + key, std::string("required for a ") + to_string(o.kind) + " but missing",
             region);
  };
  if (o.kind == ObjectKind::kCylinder) {
    require(seen_center, "center");
    require(seen_radius, "radius_m");
    require(seen_height, "height_m");
  } else if (o.kind == ObjectKind::kWire) {
    require(seen_from, "from");
    require(seen_to, "to");
    require(seen_radius, "radius_m");
  }
  return o;
}

void read_gate(Reader& r, const toml::table& t, GateSpec& g) {
  g.present = true;
  r.each(t, "gate.", [&](const std::string& k, const toml::node& v) {
    const std::string key = "gate." + k;
    if (k == "left") g.left = r.vec<2>(v, key);
    else if (k == "right") g.right = r.vec<2>(v, key);
    else return false;
    return true;
  });
}

// Value checks, shared by files and scenarios built in code. where(key) gives the
// place of a key in the file, if known.
void check(const Scenario& s, const std::string& file,
           const std::function<std::string(const std::string&)>& where) {
  auto fail = [&](const std::string& key, const std::string& why) {
    throw ScenarioError(file, key, why, where(key));
  };
  auto finite = [](double v) { return std::isfinite(v); };
  auto positive = [&](double v, const std::string& key) {
    if (!(finite(v) && v > 0.0)) fail(key, "must be > 0, got " + std::to_string(v));
  };
  auto non_negative = [&](double v, const std::string& key) {
    if (!(finite(v) && v >= 0.0)) fail(key, "must be >= 0, got " + std::to_string(v));
  };
  auto within = [&](double v, double lo, double hi, const std::string& key) {
    if (!(finite(v) && v >= lo && v <= hi))
      fail(key, "must be within [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                    std::to_string(v));
  };

  if (s.name.empty()) fail("name", "must not be empty");
  non_negative(s.duration_s, "duration_s");
  if (s.duration_s > 24 * 3600.0) fail("duration_s", "longer than a day");

  within(s.ground.slope_deg, -60.0, 60.0, "ground.slope_deg");
  within(s.ground.slope_dir_deg, -3600.0, 3600.0, "ground.slope_dir_deg");
  within(s.ground.roughness_m, 0.0, 1.0, "ground.roughness_m");
  for (std::size_t i = 0; i < s.ground.platforms.size(); ++i) {
    const PlatformSpec& p = s.ground.platforms[i];
    const std::string key = "ground.platform[" + std::to_string(i) + "].";
    for (double v : p.center)
      if (!finite(v)) fail(key + "center", "not finite");
    for (double v : p.size)
      if (!(finite(v) && v > 0.0 && v <= 1000.0)) fail(key + "size", "each extent must be within (0, 1000] m");
    if (!finite(p.yaw_deg)) fail(key + "yaw_deg", "not finite");
    within(p.height_m, -10.0, 10.0, key + "height_m");
    if (p.height_m == 0.0) fail(key + "height_m", "must not be 0 (> 0: platform, < 0: ditch)");
  }

  const SensorSpec& sn = s.sensor;
  positive(sn.rate_hz, "sensor.rate_hz");
  if (sn.rate_hz > 100.0) fail("sensor.rate_hz", "a UTM-30LX cannot turn faster than 100 Hz");
  if (sn.first_step < 0 || sn.first_step > 1080)
    fail("sensor.first_step", "must be within [0, 1080], got " + std::to_string(sn.first_step));
  if (sn.last_step < 0 || sn.last_step > 1080)
    fail("sensor.last_step", "must be within [0, 1080], got " + std::to_string(sn.last_step));
  if (sn.first_step > sn.last_step)
    fail("sensor.first_step", "first_step " + std::to_string(sn.first_step) +
                                  " is after last_step " + std::to_string(sn.last_step));
  non_negative(sn.range_sigma_m, "sensor.range_sigma_m");
  if (sn.range_sigma_m > 10.0) fail("sensor.range_sigma_m", "more than 10 m of range noise");
  within(sn.range_bias_m, -0.5, 0.5, "sensor.range_bias_m");
  positive(sn.max_range_m, "sensor.max_range_m");
  if (sn.max_range_m > 262.0)
    fail("sensor.max_range_m", "more than the 18-bit range field holds (262 m)");
  non_negative(sn.min_range_m, "sensor.min_range_m");
  if (sn.min_range_m >= sn.max_range_m)
    fail("sensor.min_range_m", "must be below max_range_m");
  within(sn.dropout, 0.0, 1.0, "sensor.dropout");
  within(sn.clock_drift_ppm, -10000.0, 10000.0, "sensor.clock_drift_ppm");
  within(sn.mixed_pixel_prob, 0.0, 1.0, "sensor.mixed_pixel_prob");
  within(sn.beam_width_deg, 0.0, 5.0, "sensor.beam_width_deg");
  within(sn.detection_threshold, 0.0, 100.0, "sensor.detection_threshold");
  within(sn.spurious_rate, 0.0, 1.0, "sensor.spurious_rate");
  within(sn.spurious_max_range_m, 0.2, 30.0, "sensor.spurious_max_range_m");
  within(sn.error_code_rate, 0.0, 1.0, "sensor.error_code_rate");
  within(sn.usb_jitter_ms, 0.0, 1000.0, "sensor.usb_jitter_ms");
  within(s.ground.reflectivity, 0.0, 1.0, "ground.reflectivity");
  within(s.ground.grass_height_m, 0.0, 2.0, "ground.grass_height_m");
  positive(s.ground.grass_density_per_m, "ground.grass_density_per_m");
  within(s.mount.vibration_deg, 0.0, 10.0, "mount.vibration_deg");
  within(s.mount.vibration_hz, 0.1, 1000.0, "mount.vibration_hz");

  within(s.mount.kappa_deg, -90.0, 90.0, "mount.kappa_deg");
  if (s.mount.mirror_steps[1] >= s.mount.mirror_steps[0] &&
      (s.mount.mirror_steps[0] < 0 || s.mount.mirror_steps[1] > 1080))  // the UTM-30LX's steps
    fail("mount.mirror_steps", "expected [first, last] with 0 <= first <= last <= 1080");
  within(s.mount.mirror_range_m, 0.0, 1.0, "mount.mirror_range_m");
  for (double v : s.mount.mirror_tilt_deg)
    if (!(finite(v) && std::abs(v) <= 45.0)) fail("mount.mirror_tilt_deg", "each tilt must be within [-45, 45] deg");
  for (double v : s.mount.lever_arm_m)
    if (!(finite(v) && std::abs(v) <= 10.0))
      fail("mount.lever_arm_m", "each component must be within [-10, 10] m");

  positive(s.nav.rate_hz, "nav.rate_hz");
  if (s.nav.rate_hz > 1000.0) fail("nav.rate_hz", "more than 1000 Hz");
  within(s.nav.attitude_sigma_deg, 0.0, 45.0, "nav.attitude_sigma_deg");
  for (double v : s.nav.attitude_bias_deg)
    if (!(finite(v) && std::abs(v) <= 45.0))
      fail("nav.attitude_bias_deg", "each component must be within [-45, 45] deg");
  within(s.nav.position_sigma_m, 0.0, 100.0, "nav.position_sigma_m");
  within(s.nav.latency_s, 0.0, 10.0, "nav.latency_s");
  within(s.nav.attitude_latency_s, 0.0, 10.0, "nav.attitude_latency_s");
  within(s.nav.time_jitter_ms, 0.0, 1000.0, "nav.time_jitter_ms");

  const FlightSpec& f = s.flight;
  positive(f.speed_mps, "flight.speed_mps");
  if (f.waypoints.size() < 2)
    fail("flight.waypoints",
         "needs at least 2 waypoints, got " + std::to_string(f.waypoints.size()));
  double length_m = 0.0;
  for (std::size_t i = 0; i < f.waypoints.size(); ++i) {
    for (double v : f.waypoints[i])
      if (!finite(v)) fail("flight.waypoints", "waypoint " + std::to_string(i) + " not finite");
    if (i > 0) {
      const auto& a = f.waypoints[i - 1];
      const auto& b = f.waypoints[i];
      length_m += std::sqrt((b[0] - a[0]) * (b[0] - a[0]) + (b[1] - a[1]) * (b[1] - a[1]) +
                            (b[2] - a[2]) * (b[2] - a[2]));
    }
  }
  if (!(length_m > 0.0)) fail("flight.waypoints", "all waypoints are the same point");
  if (!finite(f.yaw_deg)) fail("flight.yaw", "not finite");
  within(f.pitch_deg, -80.0, 80.0, "flight.pitch_deg");
  within(f.roll_deg, -80.0, 80.0, "flight.roll_deg");
  within(f.sway_deg, 0.0, 45.0, "flight.sway_deg");
  positive(f.sway_period_s, "flight.sway_period_s");
  within(f.start_hold_s, 0.0, 3600.0, "flight.start_hold_s");
  within(f.hover_yaw_rate_dps, -360.0, 360.0, "flight.hover_yaw_rate_dps");

  for (std::size_t i = 0; i < s.objects.size(); ++i) {
    const ObjectSpec& o = s.objects[i];
    const std::string p = "object[" + std::to_string(i) + "].";
    within(o.reflectivity, 0.0, 1.0, p + "reflectivity");
    switch (o.kind) {
      case ObjectKind::kBox:
        for (double v : o.center)
          if (!finite(v)) fail(p + "center", "not finite");
        for (std::size_t j = 0; j < 3; ++j)
          if (!(finite(o.size[j]) && o.size[j] > 0.0))
            fail(p + "size", "each extent must be > 0, got " + std::to_string(o.size[j]));
        if (!finite(o.yaw_deg)) fail(p + "yaw_deg", "not finite");
        non_negative(o.base_m, p + "base_m");
        break;
      case ObjectKind::kCylinder:
        for (double v : o.center)
          if (!finite(v)) fail(p + "center", "not finite");
        positive(o.radius_m, p + "radius_m");
        positive(o.height_m, p + "height_m");
        non_negative(o.base_m, p + "base_m");
        break;
      case ObjectKind::kWire: {
        positive(o.radius_m, p + "radius_m");
        double len2 = 0.0;
        for (std::size_t j = 0; j < 3; ++j) {
          if (!finite(o.from[j]) || !finite(o.to[j])) fail(p + "from", "not finite");
          len2 += (o.to[j] - o.from[j]) * (o.to[j] - o.from[j]);
        }
        if (!(len2 > 0.0)) fail(p + "to", "a wire needs two different end points");
        break;
      }
    }
  }
  if (s.gate.present && s.gate.left == s.gate.right)
    fail("gate.right", "the two pillars are at the same place");
}

}  // namespace

ScenarioError::ScenarioError(const std::string& file, const std::string& key,
                             const std::string& why, const std::string& where)
    : std::runtime_error(compose(file, key, why, where)), file_(file), key_(key), why_(why) {}

const char* to_string(ObjectKind kind) {
  switch (kind) {
    case ObjectKind::kBox: return "box";
    case ObjectKind::kCylinder: return "cylinder";
    case ObjectKind::kWire: return "wire";
  }
  return "?";
}

void validate_scenario(const Scenario& s) {
  check(s, s.file, [](const std::string&) { return std::string(); });
}

Scenario parse_scenario(std::string_view toml_text, const std::string& name_for_messages) {
  toml::table root;
  try {
    root = toml::parse(toml_text, name_for_messages);
  } catch (const toml::parse_error& e) {
    throw ScenarioError(name_for_messages, "", "TOML syntax: " + std::string(e.description()),
                        place(e.source()));
  }
  Scenario s;
  s.file = name_for_messages;
  Reader r(name_for_messages);
  r.each(root, "", [&](const std::string& k, const toml::node& v) {
    if (k == "name") s.name = r.string(v, k);
    else if (k == "seed") {
      const std::int64_t seed = r.integer(v, k);
      if (seed < 0) r.fail(k, "must be >= 0, got " + std::to_string(seed), &v.source());
      s.seed = static_cast<std::uint64_t>(seed);
    } else if (k == "duration_s") s.duration_s = r.number(v, k);
    else if (k == "ground") read_ground(r, r.table(v, k), s.ground);
    else if (k == "sensor") read_sensor(r, r.table(v, k), s.sensor);
    else if (k == "mount") read_mount(r, r.table(v, k), s.mount);
    else if (k == "nav") read_nav(r, r.table(v, k), s.nav);
    else if (k == "flight") read_flight(r, r.table(v, k), s.flight);
    else if (k == "gate") read_gate(r, r.table(v, k), s.gate);
    else if (k == "object") {
      r.remember(k, v);
      const toml::array* a = v.as_array();
      if (!a || !a->is_array_of_tables())
        r.fail(k, "expected [[object]] tables", &v.source());
      for (std::size_t i = 0; i < a->size(); ++i)
        s.objects.push_back(read_object(r, *(*a)[i].as_table(), i));
    } else {
      return false;
    }
    return true;
  });
  check(s, name_for_messages, [&](const std::string& key) { return r.where(key); });
  return s;
}

Scenario load_scenario(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ScenarioError(path, "", "cannot open the file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ScenarioError(path, "", "read error");
  return parse_scenario(text.str(), path);
}

slant::Mount mount_of(const MountSpec& spec) {
  slant::Mount m;
  m.kappa_rad = spec.kappa_deg * slant::kDegToRad;
  m.lever_arm_body = Eigen::Vector3d(spec.lever_arm_m[0], spec.lever_arm_m[1], spec.lever_arm_m[2]);
  m.upside_down = spec.upside_down;
  m.mirror.first_step = spec.mirror_steps[0];
  m.mirror.last_step = spec.mirror_steps[1];
  m.mirror.range_m = spec.mirror_range_m;
  m.mirror.tilt_forward_rad = spec.mirror_tilt_deg[0] * slant::kDegToRad;
  m.mirror.tilt_right_rad = spec.mirror_tilt_deg[1] * slant::kDegToRad;
  return m;
}

}  // namespace slant::sim
