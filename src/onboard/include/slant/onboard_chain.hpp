#pragma once
// The onboard processing chain behind the links: scanner bytes -> the SCIP
// parser -> scans placed in host time -> the pipeline; navigation datagrams
// -> the MAVLink decoder -> the navigation buffer. The replay and the daemon
// run exactly this code. No allocation per scan or datagram.
#include <cstdint>
#include <functional>

#include "slant/config_file.hpp"
#include "slant/hokuyo/parser.hpp"
#include "slant/mavlink/nav_decoder.hpp"
#include "slant/nav_buffer.hpp"
#include "slant/pipeline.hpp"

namespace slant {

struct ChainCounters {
  std::uint64_t scans_processed = 0;
  std::uint64_t scans_without_nav = 0;  // processed, but no pose: no height, no points
  std::uint64_t nav_samples = 0;
  std::uint64_t nav_out_of_order = 0;
};

class OnboardChain : private hokuyo::ScipListener {
 public:
  // Called after each processed scan; t_arrival_ns is when its last byte came.
  using ScanHandler = std::function<void(const ScanResult&, const Scan&, std::int64_t t_arrival_ns)>;
  using ErrorHandler = std::function<void(const hokuyo::ScipError&)>;

  OnboardChain(const Config& config, ScanHandler on_scan, ErrorHandler on_error = {});

  // Bytes read from the scanner at host time t_ns (a chunk may end mid-line).
  void scanner_bytes(const std::uint8_t* data, std::size_t n, std::int64_t t_ns);
  // A scan already decoded and placed in time by the driver.
  void scan(const Scan& scan, std::int64_t t_arrival_ns);
  // One navigation datagram received at host time t_ns.
  void nav_datagram(const std::uint8_t* data, std::size_t n, std::int64_t t_ns,
                    const sockaddr* from = nullptr, socklen_t from_len = 0);

  const Pipeline& pipeline() const { return pipeline_; }
  const NavBuffer& nav() const { return nav_; }
  const hokuyo::ScipParser& parser() const { return parser_; }
  const mavlink::NavDecoder& nav_decoder() const { return nav_decoder_; }
  mavlink::NavDecoder& nav_decoder() { return nav_decoder_; }
  const ChainCounters& counters() const { return counters_; }

 private:
  void on_scan(const Scan& scan, const hokuyo::ScipReplyInfo& info) override;
  void on_reply(const hokuyo::ScipReplyInfo&, const hokuyo::ScipReplyLines&) override {}
  void on_error(const hokuyo::ScipError& error) override;

  Config config_;
  Pipeline pipeline_;
  NavBuffer nav_;
  hokuyo::ScipParser parser_;
  mavlink::NavDecoder nav_decoder_;
  mavlink::NavBatch batch_;
  Scan timed_;
  int timed_values_ = 0;       // timed_'s ranges past this are 0
  int timed_intensities_ = 0;  // and its intensities
  ScanHandler on_scan_;
  ErrorHandler on_error_;
  std::int64_t chunk_t_ns_ = 0;
  ChainCounters counters_;
};

// NavDecoder settings from the link configuration.
mavlink::NavDecoderConfig nav_decoder_config(const LinkConfig& links);

}  // namespace slant
