#pragma once
// MAVLink messages slant sends and receives (specs/mavlink.md), as plain
// structs with units in the names. The framing itself comes from the C headers
// pymavlink's mavgen generates from src/mavlink/slant.xml; this header does not
// include them, so users of slant::mavlink need not see the C API.
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace slant::mavlink {

enum class Protocol : std::uint8_t { kV1 = 1, kV2 = 2 };

// Longest frame on the wire: v2 header 10 + payload 255 + crc 2 + signature 13.
inline constexpr std::size_t kMaxFrameBytes = 280;
using FrameBuffer = std::array<std::uint8_t, kMaxFrameBytes>;

// Message ids (common.xml and the slant dialect, slant.xml).
inline constexpr std::uint32_t kMsgIdHeartbeat = 0;
inline constexpr std::uint32_t kMsgIdAttitude = 30;
inline constexpr std::uint32_t kMsgIdAttitudeQuaternion = 31;
inline constexpr std::uint32_t kMsgIdLocalPositionNed = 32;
inline constexpr std::uint32_t kMsgIdDistanceSensor = 132;
inline constexpr std::uint32_t kMsgIdStatustext = 253;
inline constexpr std::uint32_t kMsgIdObstacleDistance = 330;
inline constexpr std::uint32_t kMsgIdSlantObstacleBox = 41000;
inline constexpr std::uint32_t kMsgIdSlantGate = 41001;
inline constexpr std::uint32_t kMsgIdSlantHealth = 41002;

// A few enum values of common.xml the daemon uses.
inline constexpr std::uint8_t kMavTypeOnboardController = 18;
inline constexpr std::uint8_t kMavAutopilotInvalid = 8;
inline constexpr std::uint8_t kMavStateActive = 4;
inline constexpr std::uint8_t kMavDistanceSensorLaser = 0;
inline constexpr std::uint8_t kMavSensorRotationPitch270 = 25;  // looking down
inline constexpr std::uint8_t kMavFrameBodyFrd = 12;
inline constexpr std::uint8_t kMavSeverityInfo = 6;

struct Heartbeat {
  std::uint8_t type = kMavTypeOnboardController;
  std::uint8_t autopilot = kMavAutopilotInvalid;
  std::uint8_t base_mode = 0;
  std::uint32_t custom_mode = 0;
  std::uint8_t system_status = kMavStateActive;
};

// DISTANCE_SENSOR; the defaults describe slant's height: a laser looking down.
struct DistanceSensor {
  std::uint32_t time_boot_ms = 0;
  std::uint16_t min_distance_cm = 0;
  std::uint16_t max_distance_cm = 0;
  std::uint16_t current_distance_cm = 0;
  std::uint8_t type = kMavDistanceSensorLaser;
  std::uint8_t id = 0;
  std::uint8_t orientation = kMavSensorRotationPitch270;
  std::uint8_t covariance_cm2 = 255;  // 255 = unknown
  // Extensions (v2 only; zeros are trimmed off the wire).
  float horizontal_fov_rad = 0.0f;
  float vertical_fov_rad = 0.0f;
  std::array<float, 4> quaternion{0.0f, 0.0f, 0.0f, 0.0f};  // all zero = use orientation
  std::uint8_t signal_quality_pct = 0;                       // 0 = unknown
};

// OBSTACLE_DISTANCE (v2 only): distances in sectors around the vehicle.
struct ObstacleDistance {
  static constexpr std::uint16_t kUnknown = std::numeric_limits<std::uint16_t>::max();
  std::uint64_t time_usec = 0;
  std::uint8_t sensor_type = kMavDistanceSensorLaser;
  std::array<std::uint16_t, 72> distances_cm{};  // kUnknown = not known, max+1 = no obstacle
  std::uint8_t increment_deg = 0;
  std::uint16_t min_distance_cm = 0;
  std::uint16_t max_distance_cm = 0;
  float increment_deg_f = 0.0f;   // overrides increment_deg when non-zero
  float angle_offset_deg = 0.0f;  // of sector 0, from the frame's forward axis
  std::uint8_t frame = kMavFrameBodyFrd;
};

// Values of SLANT_BOX_FLAGS, SLANT_GATE_STATE, SLANT_SCANNER_STATE and
// SLANT_HEALTH_FLAGS (slant.xml).
enum BoxFlags : std::uint8_t {
  kBoxNew = 1,
  kBoxGatePillar = 2,
  kBoxAtRangeLimit = 4,
  kBoxRemoved = 8,
};
enum class GateState : std::uint8_t { kNone = 0, kTentative = 1, kConfirmed = 2, kPassed = 3 };
enum class ScannerState : std::uint8_t {
  kUnknown = 0,
  kConnecting = 1,
  kStarting = 2,
  kStreaming = 3,
  kStalled = 4,
  kFailed = 5,
};
enum HealthFlags : std::uint8_t {
  kHealthHeightValid = 1,
  kHealthNavOk = 2,
  kHealthScannerOk = 4,
  kHealthRecording = 8,
};

// SLANT_OBSTACLE_BOX: an axis-aligned box in local NED [m].
struct ObstacleBox {
  std::uint64_t time_usec = 0;
  std::uint16_t id = 0;
  std::uint16_t count = 0;  // boxes in this output cycle
  std::array<float, 3> min_ned{};
  std::array<float, 3> max_ned{};
  std::array<float, 3> centroid_ned{};
  std::uint32_t hits = 0;
  std::uint8_t flags = 0;  // BoxFlags
};

// SLANT_GATE: the tracked gate and a waypoint to fly through it, local NED [m].
struct Gate {
  std::uint64_t time_usec = 0;
  std::uint16_t id = 0;
  GateState state = GateState::kNone;
  std::array<float, 3> left_ned{};
  std::array<float, 3> right_ned{};
  std::array<float, 3> center_ned{};
  std::array<float, 2> normal_ne{};  // unit passage direction
  float width_m = 0.0f;
  std::uint32_t hits = 0;
  float confidence = 0.0f;  // 0..1
  std::array<float, 3> waypoint_ned{};
  float approach_yaw_rad = 0.0f;
};

// SLANT_HEALTH.
struct Health {
  std::uint64_t time_usec = 0;
  std::uint32_t cycle_time_last_us = 0;
  std::uint32_t cycle_time_worst_us = 0;
  std::uint32_t deadline_misses = 0;
  std::uint32_t scans_processed = 0;
  std::uint32_t scans_dropped = 0;
  std::uint32_t nav_age_ms = std::numeric_limits<std::uint32_t>::max();  // max = none yet
  std::uint16_t boxes = 0;
  ScannerState scanner_state = ScannerState::kUnknown;
  std::uint8_t flags = 0;  // HealthFlags
  float height_m = std::numeric_limits<float>::quiet_NaN();
};

}  // namespace slant::mavlink
