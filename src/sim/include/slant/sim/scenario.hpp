#pragma once
// A simulated world, flight, sensor and navigation error, as a scenario TOML file
// describes it (specs/scenario.md). Every member carries the default of the spec.
#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "slant/geometry.hpp"

namespace slant::sim {

// Thrown at start-up for a scenario that cannot be flown. what() reads
// "<file>:<line>:<col>: <key>: <why>" (line and column when the key has a place).
class ScenarioError : public std::runtime_error {
 public:
  ScenarioError(const std::string& file, const std::string& key, const std::string& why,
                const std::string& where = {});
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& why() const { return why_; }

 private:
  std::string file_;
  std::string key_;
  std::string why_;
};

// A level patch of ground: raised (a platform, a low roof, a loading ramp's top)
// or sunk (a ditch, a pit). Its surface is flat at the ground height at its
// centre + height_m; its sides are vertical. Patches must not overlap.
struct PlatformSpec {
  std::array<double, 2> center{0.0, 0.0};  // n, e
  std::array<double, 2> size{4.0, 4.0};    // extent along its own x, y
  double yaw_deg = 0.0;                    // rotation of its own x from north
  double height_m = 0.3;                   // > 0: platform; < 0: ditch
};

struct GroundSpec {
  double slope_deg = 0.0;      // rising toward slope_dir_deg
  double slope_dir_deg = 0.0;  // direction of steepest ascent, from north, clockwise
  double roughness_m = 0.0;    // std of a smooth random height field
  std::vector<PlatformSpec> platforms;
  // Effects of a real sensor over real ground (scenarios/scenario.md); the
  // defaults leave them off.
  double reflectivity = 0.3;          // of the soil and grass, for the return probability
  double grass_height_m = 0.0;        // grass or crop over the soil (truth height is to the soil)
  double grass_density_per_m = 20.0;  // extinction of the beam per metre of path in the grass
};

enum class TimestampAt { kStep0, kRear };

struct SensorSpec {
  double rate_hz = 40.0;
  int first_step = 0;
  int last_step = 1080;
  double range_sigma_m = 0.01;
  double range_bias_m = 0.0;  // the unit's systematic range error (colour, calibration): every range
  double max_range_m = 30.0;
  double min_range_m = 0.023;
  double dropout = 0.0;
  TimestampAt timestamp_at = TimestampAt::kStep0;
  double clock_drift_ppm = 0.0;
  // Effects of a real UTM-30LX (scenarios/scenario.md); the defaults leave them off.
  double mixed_pixel_prob = 0.0;     // a beam straddling a depth edge returns a range between
  double beam_width_deg = 0.25;      // angular footprint of the beam in the scan plane
  double detection_threshold = 0.0;  // return probability 1 - exp(-signal / this); 0: always
  double spurious_rate = 0.0;        // share of steps with a short spurious return (dust, debris)
  double spurious_max_range_m = 2.0; // spurious returns lie between 0.1 m and this
  double error_code_rate = 0.0;      // share of steps with code 3 (measurement error)
  double usb_jitter_ms = 0.0;        // mean of an exponential extra delay of each scan's bytes
};

struct MountSpec {
  double kappa_deg = 12.0;
  std::array<double, 3> lever_arm_m{0.0, 0.0, 0.0};  // FRD
  bool upside_down = false;
  double vibration_deg = 0.0;  // amplitude of the scanner's roll and pitch vibration (not in nav)
  double vibration_hz = 23.0;  // its frequency (rotor)
  // A mirror turning the steps mirror_steps to the ground below (no mirror
  // while last < first): where the middle step's ray meets it, and the
  // deflected ray's tilt from straight down, forward and right.
  std::array<int, 2> mirror_steps{0, -1};
  double mirror_range_m = 0.05;
  std::array<double, 2> mirror_tilt_deg{0.0, 0.0};
};

struct NavSpec {
  double rate_hz = 50.0;
  double attitude_sigma_deg = 0.0;
  std::array<double, 3> attitude_bias_deg{0.0, 0.0, 0.0};  // roll, pitch, yaw
  double position_sigma_m = 0.0;
  double latency_s = 0.0;
  double attitude_latency_s = 0.0;  // the attitude sent is this old at its validity time
  double time_jitter_ms = 0.0;      // std of the error of time_boot_ms
};

struct FlightSpec {
  double speed_mps = 5.0;
  std::vector<std::array<double, 3>> waypoints{{-40.0, 0.0, -3.0}, {20.0, 0.0, -3.0}};  // n, e, d
  bool yaw_along_path = true;  // yaw = "path"
  double yaw_deg = 0.0;        // fixed heading when !yaw_along_path
  double pitch_deg = 0.0;
  double roll_deg = 0.0;
  double sway_deg = 0.0;
  double sway_period_s = 4.0;
  double start_hold_s = 0.0;        // time at the first waypoint before the flight moves (on the ground before take-off)
  double hover_yaw_rate_dps = 0.0;  // during the hover at the end the heading turns at this rate
};

enum class ObjectKind { kBox, kCylinder, kWire };

struct ObjectSpec {
  ObjectKind kind = ObjectKind::kBox;
  // box and cylinder
  std::array<double, 2> center{0.0, -3.0};  // n, e
  double base_m = 0.0;                      // bottom above the local ground
  // box
  std::array<double, 3> size{0.1, 0.1, 6.0};  // own x, own y, height
  double yaw_deg = 0.0;
  // cylinder and wire
  double radius_m = 0.0;
  // cylinder
  double height_m = 0.0;
  // wire
  std::array<double, 3> from{0.0, 0.0, 0.0};  // n, e, d
  std::array<double, 3> to{0.0, 0.0, 0.0};
  // all kinds: for the return probability and the intensity
  double reflectivity = 0.8;
};

struct GateSpec {
  bool present = false;
  std::array<double, 2> left{0.0, -3.0};  // n, e
  std::array<double, 2> right{0.0, 3.0};
};

struct Scenario {
  std::string name = "imav2010-gate";
  std::uint64_t seed = 1;
  double duration_s = 0.0;  // 0: until the last waypoint
  GroundSpec ground;
  SensorSpec sensor;
  MountSpec mount;
  NavSpec nav;
  FlightSpec flight;
  std::vector<ObjectSpec> objects;
  GateSpec gate;
  std::string file;  // where it was read from ("" when built in code)
};

// Reads and checks a scenario file; throws ScenarioError (also for an unreadable file).
Scenario load_scenario(const std::string& path);

// The scenario's mount as the core describes one: what the simulator casts
// with, and what a replay or slantd --sim takes for the simulated scanner.
slant::Mount mount_of(const MountSpec& spec);

// The same for TOML text already in memory; messages name `name_for_messages`.
Scenario parse_scenario(std::string_view toml_text, const std::string& name_for_messages);

// Checks the values of a scenario built in code (parse_scenario calls it too).
void validate_scenario(const Scenario& s);

const char* to_string(ObjectKind kind);

}  // namespace slant::sim
