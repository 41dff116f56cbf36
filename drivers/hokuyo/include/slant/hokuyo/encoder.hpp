#pragma once
// SCIP 2.0 reply encoder: what a UTM-30LX sends. Used by the simulator (into
// recordings) and the emulator (live). Writes into caller buffers, no allocation.
// Every function returns the bytes written, or 0 if cap is too small or the
// arguments are invalid (status not 2 chars, chars_per_value not 2 or 3, ...).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "slant/hokuyo/sensor_info.hpp"

namespace slant::hokuyo {

// Bytes of a scan reply: echo LF, status+sum LF, time+sum LF, data blocks of 64
// chars each + sum + LF, LF.
constexpr std::size_t scan_reply_size(std::size_t echo_len, int count, int chars_per_value,
                                      bool with_intensity) {
  const std::size_t data = static_cast<std::size_t>(count) *
                           static_cast<std::size_t>(chars_per_value) * (with_intensity ? 2u : 1u);
  const std::size_t blocks = (data + 63) / 64;
  return echo_len + 1 + 4 + 6 + data + 2 * blocks + 1;
}

// One complete scan reply. ME: pass intensities; range and intensity are
// interleaved per step (3 + 3 chars) in the same block stream. Values too large
// for the char count are clamped.
std::size_t encode_scan_reply(std::string_view echo, std::string_view status,
                              std::uint32_t sensor_time_ms, const std::uint32_t* ranges, int count,
                              int chars_per_value /*3 for MD/GD/ME, 2 for MS/GS*/,
                              const std::uint32_t* intensities /*nullptr unless ME*/, char* out,
                              std::size_t cap);

// A reply without scan data: echo, status(+sum), each data line with its sum (an
// info line "KEY:VALUE" with a 4-capital key gets ";" + the sum of KEY:VALUE),
// then the empty line.
std::size_t encode_reply(std::string_view echo, std::string_view status,
                         const std::string_view* data_lines, int n_lines, char* out,
                         std::size_t cap);

// The UTM-30LX's standard replies.
std::size_t encode_vv_reply(std::string_view echo, const VersionInfo& version, char* out,
                            std::size_t cap);
std::size_t encode_pp_reply(std::string_view echo, const SensorParameters& params, char* out,
                            std::size_t cap);
std::size_t encode_ii_reply(std::string_view echo, const SensorState& state, char* out,
                            std::size_t cap);
// TM1: echo, 00P, the 4-char sensor time + sum, empty line.
std::size_t encode_tm1_reply(std::string_view echo, std::uint32_t sensor_time_ms, char* out,
                             std::size_t cap);

// Echo of a streamed scan for request `request` ("MDsssseeeeccinn[;tag]") with
// `remaining` scans to go: the request with its nn field replaced. Writes into
// out (at least request.size() chars) and returns the view; empty if request is
// not an MD/ME/MS command line.
std::string_view scan_echo(std::string_view request, int remaining, char* out, std::size_t cap);

}  // namespace slant::hokuyo
