#include "slant/onboard_chain.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace slant {

mavlink::NavDecoderConfig nav_decoder_config(const LinkConfig& links) {
  mavlink::NavDecoderConfig c;
  c.sources.clear();
  for (const NavSource& s : links.nav_sources) {
    c.sources.push_back(mavlink::NavSource{static_cast<std::uint8_t>(s.sysid), static_cast<std::uint8_t>(s.compid)});
  }
  c.source_address = links.nav_source_address;
  if (!links.signing_key_hex.empty()) {
    std::array<std::uint8_t, 32> key{};
    for (std::size_t i = 0; i < key.size(); ++i) {
      key[i] = static_cast<std::uint8_t>(std::stoul(links.signing_key_hex.substr(2 * i, 2), nullptr, 16));
    }
    c.signing_key = key;
  }
  return c;
}

OnboardChain::OnboardChain(const Config& config, ScanHandler on_scan, ErrorHandler on_error)
    : config_(config),
      pipeline_(config.pipeline),
      nav_(static_cast<std::int64_t>(std::llround(config.links.nav_timeout_s * 1e9))),
      parser_(*this),
      nav_decoder_(nav_decoder_config(config.links)),
      on_scan_(std::move(on_scan)),
      on_error_(std::move(on_error)) {}

void OnboardChain::scanner_bytes(const std::uint8_t* data, std::size_t n, std::int64_t t_ns) {
  chunk_t_ns_ = t_ns;
  parser_.feed(reinterpret_cast<const char*>(data), n);
}

void OnboardChain::on_scan(const Scan& s, const hokuyo::ScipReplyInfo&) {
  // Placed in time from its arrival: the last byte came transfer_delay after
  // the last step was measured (one turn = 1440 steps = 25 ms at 40 Hz).
  // The parser's scan is 0 past its values (and in the intensities when it
  // has none): copying what either scan holds makes timed_ equal to it without
  // moving both whole arrays (8.6 kB) per scan. Every field of Scan is copied.
  const int values = std::min(std::max(s.count, 0), kMaxSteps);
  const int intensities = s.has_intensity ? values : 0;
  const int copy_ranges = std::max(values, timed_values_);
  const int copy_intensities = std::max(intensities, timed_intensities_);
  std::copy_n(s.range_mm.begin(), copy_ranges, timed_.range_mm.begin());
  std::copy_n(s.intensity.begin(), copy_intensities, timed_.intensity.begin());
  timed_values_ = values;
  timed_intensities_ = intensities;
  timed_.copy_header_from(s);
  const int last_step = s.step_of(s.count - 1);
  const double transfer_ns = config_.scanner.transfer_delay_ms * 1e6;
  timed_.t_step0_ns = chunk_t_ns_ - (last_step + 1) * timed_.step_period_ns -
                      static_cast<std::int64_t>(std::llround(transfer_ns));
  scan(timed_, chunk_t_ns_);
}

void OnboardChain::scan(const Scan& s, std::int64_t t_arrival_ns) {
  const ScanResult& r = pipeline_.process(s, nav_);
  ++counters_.scans_processed;
  if (r.pose_status != PoseStatus::kOk) ++counters_.scans_without_nav;
  if (on_scan_) on_scan_(r, s, t_arrival_ns);
}

void OnboardChain::on_error(const hokuyo::ScipError& error) {
  if (on_error_) on_error_(error);
}

void OnboardChain::nav_datagram(const std::uint8_t* data, std::size_t n, std::int64_t t_ns,
                                const sockaddr* from, socklen_t from_len) {
  nav_decoder_.feed(data, n, t_ns, from, from_len, batch_);
  for (int i = 0; i < batch_.attitude_count; ++i) {
    if (nav_.add(batch_.attitude[static_cast<std::size_t>(i)])) ++counters_.nav_samples; else ++counters_.nav_out_of_order;
  }
  for (int i = 0; i < batch_.position_count; ++i) {
    if (nav_.add(batch_.position[static_cast<std::size_t>(i)])) ++counters_.nav_samples; else ++counters_.nav_out_of_order;
  }
}

}  // namespace slant
