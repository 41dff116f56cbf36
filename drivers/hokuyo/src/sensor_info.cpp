#include "slant/hokuyo/sensor_info.hpp"

#include <charconv>

#include "slant/hokuyo/encoding.hpp"
#include "slant/scan.hpp"

namespace slant::hokuyo {

namespace {

InfoParseResult fail(std::string_view key, std::string_view why) { return {false, key, why}; }

InfoParseResult read_int(const ScipReplyLines& lines, std::string_view key, int& out) {
  std::string_view v;
  if (!lines.find(key, v)) return fail(key, "missing");
  int value = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), value);
  if (ec != std::errc() || end != v.data() + v.size()) return fail(key, "not an integer");
  out = value;
  return {};
}

InfoParseResult read_text(const ScipReplyLines& lines, std::string_view key, std::string& out) {
  std::string_view v;
  if (!lines.find(key, v)) return fail(key, "missing");
  out.assign(v.data(), v.size());
  return {};
}

}  // namespace

InfoParseResult parse_sensor_parameters(const ScipReplyLines& lines, SensorParameters& out) {
  SensorParameters p;
  InfoParseResult r;
  if (!(r = read_text(lines, "MODL", p.model)).ok) return r;
  if (!(r = read_int(lines, "DMIN", p.dmin_mm)).ok) return r;
  if (!(r = read_int(lines, "DMAX", p.dmax_mm)).ok) return r;
  if (!(r = read_int(lines, "ARES", p.ares)).ok) return r;
  if (!(r = read_int(lines, "AMIN", p.amin)).ok) return r;
  if (!(r = read_int(lines, "AMAX", p.amax)).ok) return r;
  if (!(r = read_int(lines, "AFRT", p.afrt)).ok) return r;
  if (!(r = read_int(lines, "SCAN", p.scan_rpm)).ok) return r;
  if (p.dmin_mm <= 0 || p.dmax_mm <= p.dmin_mm) return fail("DMAX", "not above DMIN > 0");
  if (p.ares <= 0) return fail("ARES", "not positive");
  if (p.amin < 0 || p.amax < p.amin || p.amax >= p.ares) return fail("AMAX", "outside AMIN..ARES");
  if (p.afrt < p.amin || p.afrt > p.amax) return fail("AFRT", "outside AMIN..AMAX");
  if (p.amax - p.amin + 1 > kMaxSteps) return fail("AMAX", "more steps than slant::kMaxSteps");
  if (p.scan_rpm <= 0) return fail("SCAN", "not positive");
  out = std::move(p);
  return {};
}

InfoParseResult parse_version_info(const ScipReplyLines& lines, VersionInfo& out) {
  VersionInfo v;
  InfoParseResult r;
  if (!(r = read_text(lines, "VEND", v.vendor)).ok) return r;
  if (!(r = read_text(lines, "PROD", v.product)).ok) return r;
  if (!(r = read_text(lines, "FIRM", v.firmware)).ok) return r;
  if (!(r = read_text(lines, "PROT", v.protocol)).ok) return r;
  if (!(r = read_text(lines, "SERI", v.serial)).ok) return r;
  out = std::move(v);
  return {};
}

bool parse_tm1_time(const ScipReplyLines& lines, std::uint32_t& sensor_time_ms) {
  for (const ScipLine& l : lines) {
    if (!l.is_info && l.payload.size() == 4) return decode_chars(l.payload.data(), 4, sensor_time_ms);
  }
  return false;
}

}  // namespace slant::hokuyo
