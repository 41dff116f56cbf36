#pragma once
// What the sensor says about itself: PP (parameters), VV (version), II (state).
// Defaults are the UTM-30LX values of scip2.md.
#include <cstdint>
#include <string>
#include <string_view>

#include "slant/hokuyo/reply.hpp"

namespace slant::hokuyo {

// PP reply. The driver takes these from the sensor, never hard-coded.
struct SensorParameters {
  std::string model = "UTM-30LX";
  int dmin_mm = 23;
  int dmax_mm = 30000;
  int ares = 1440;  // steps per turn
  int amin = 0;     // first measurable step
  int amax = 1080;  // last measurable step
  int afrt = 540;   // step straight ahead
  int scan_rpm = 2400;

  // One turn of the mirror, and the time between two steps.
  std::int64_t scan_period_ns() const { return 60'000'000'000LL / scan_rpm; }
  std::int64_t step_period_ns() const {
    return 60'000'000'000LL / (static_cast<std::int64_t>(scan_rpm) * ares);
  }
};

// VV reply.
struct VersionInfo {
  std::string vendor = "Hokuyo Automatic Co.,Ltd.";
  std::string product = "SOKUIKI Sensor TOP-URG UTM-30LX";
  std::string firmware = "1.1.01(16/Nov./2009)";
  std::string protocol = "SCIP 2.0";
  std::string serial = "H0000001";
};

// II reply (the fields that matter to a driver; texts as the UTM-30LX words them).
struct SensorState {
  std::string model = "UTM-30LX(Hokuyo Automatic Co.,Ltd.)";
  bool laser_on = false;
  int scan_rpm = 2400;
  std::string measure_mode = "Measuring by Normal Mode";
  std::string bit_rate = "USB only";
  std::uint32_t time_ms = 0;  // sensor clock, 24 bit
  std::string status = "Stable 000 no error.";
};

// Outcome of reading an info reply: ok, or which key was missing / bad and why.
struct InfoParseResult {
  bool ok = true;
  std::string_view key;
  std::string_view why;
};

// Reads a PP reply. Every key must be there and make sense (amin <= afrt <= amax
// < ares, amax - amin + 1 <= slant::kMaxSteps, 0 < dmin < dmax, scan > 0).
InfoParseResult parse_sensor_parameters(const ScipReplyLines& lines, SensorParameters& out);
InfoParseResult parse_version_info(const ScipReplyLines& lines, VersionInfo& out);

// Reads the time line of a TM1 reply (4 chars, 24 bit).
bool parse_tm1_time(const ScipReplyLines& lines, std::uint32_t& sensor_time_ms);

}  // namespace slant::hokuyo
