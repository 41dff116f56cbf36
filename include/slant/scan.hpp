#pragma once
// One decoded sweep of the scanner, as the SCIP parser delivers it and the
// pipeline consumes it. Fixed capacity: no allocation per scan.
#include <array>
#include <cstdint>

namespace slant {

// UTM-30LX geometry (PP reply: AMIN 0, AMAX 1080, AFRT 540, ARES 1440).
inline constexpr int kMaxSteps = 1081;
inline constexpr int kFrontStep = 540;
inline constexpr int kStepsPerTurn = 1440;

// Range values below DMIN are error codes, not distances (scip2.md).
enum class RangeCode : std::uint32_t {
  kNoObject = 1,
  kTooNear = 2,
  kMeasurementError = 3,
  kOutOfRangeNear = 4,
  kOther = 5,
};

struct Scan {
  int first_step = 0;  // step of range_mm[0]
  int last_step = -1;  // inclusive
  int cluster = 1;     // steps per value (SCIP cc, 0 read as 1)
  int count = 0;       // number of values in range_mm
  std::uint32_t sensor_time_ms = 0;  // raw 24-bit sensor timestamp
  // Host monotonic time of step 0 and the time between two steps; filled by
  // whoever knows the link timing (driver clock filter or replay).
  std::int64_t t_step0_ns = 0;
  std::int64_t step_period_ns = 17361;  // 25 ms / 1440
  bool has_intensity = false;
  std::array<std::uint32_t, kMaxSteps> range_mm{};
  std::array<std::uint32_t, kMaxSteps> intensity{};

  // Step index of value i (the centre step of its cluster for cc > 1 is not
  // modelled: the first step of the cluster is used).
  int step_of(int i) const { return first_step + i * cluster; }
  std::int64_t time_of_step_ns(int step) const { return t_step0_ns + step * step_period_ns; }
  // Every field but the two value arrays (whose copy is the caller's: how many).
  void copy_header_from(const Scan& o) {
    first_step = o.first_step;
    last_step = o.last_step;
    cluster = o.cluster;
    count = o.count;
    sensor_time_ms = o.sensor_time_ms;
    t_step0_ns = o.t_step0_ns;
    step_period_ns = o.step_period_ns;
    has_intensity = o.has_intensity;
  }
};

}  // namespace slant
