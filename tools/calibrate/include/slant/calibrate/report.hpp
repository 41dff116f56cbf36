#pragma once
// slant-calibrate's output (cli.md): a TOML [mount] table to paste into the
// configuration, one estimate a line with its uncertainty and the value it
// replaces as a comment; what the flight does not make observable is left
// out with a comment saying why; the data and the ground plane as comments.
#include <string>

#include "slant/calibrate/mirror_estimator.hpp"
#include "slant/calibrate/mount_estimator.hpp"
#include "slant/calibrate/recording_rays.hpp"
#include "slant/calibrate/time_offset.hpp"
#include "slant/config_file.hpp"

namespace slant::calibrate {

struct ReportInput {
  std::string log_name;
  std::string mount_source;  // where the configured mount came from
  const EstimateResult* estimate = nullptr;
  const RayCounters* counters = nullptr;
  const Config* configured = nullptr;
  const EstimatorOptions* options = nullptr;
  // The navigation's time offset: printed as a [pipeline] table after
  // [mount]; null: not estimated (--no-time-offset).
  const OffsetResult* offset = nullptr;
  // The mirror's fit, printed in [mount] after the mount's keys; null: no mirror.
  const MirrorEstimate* mirror = nullptr;
};

std::string format_report(const ReportInput& in);

// Why a parameter was left out, in words (for the comment lines).
std::string why_not_observable(Param p, const EstimateResult& e);

}  // namespace slant::calibrate
