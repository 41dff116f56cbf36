// libFuzzer: the MAVLink navigation input on arbitrary datagrams, with and
// without signing required. Every sample that comes out must be finite and
// within the plausibility limits; every datagram is counted exactly once.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "slant/mavlink/nav_decoder.hpp"

namespace {

void check(const slant::mavlink::NavBatch& b, const slant::mavlink::NavDecoderConfig& c) {
  if (b.attitude_count < 0 || b.attitude_count > slant::mavlink::NavBatch::kCapacity) std::abort();
  if (b.position_count < 0 || b.position_count > slant::mavlink::NavBatch::kCapacity) std::abort();
  for (int i = 0; i < b.attitude_count; ++i) {
    const auto& q = b.attitude[static_cast<std::size_t>(i)].q_ned_body;
    if (!std::isfinite(q.norm()) || std::abs(q.norm() - 1.0) > 1e-6) std::abort();
  }
  for (int i = 0; i < b.position_count; ++i) {
    const auto& p = b.position[static_cast<std::size_t>(i)];
    if (!p.p_ned.allFinite() || !p.v_ned.allFinite()) std::abort();
    if (p.p_ned.cwiseAbs().maxCoeff() > c.max_abs_position_m) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static slant::mavlink::NavDecoder plain;  // state carries over, as on the link
  static slant::mavlink::NavDecoder signed_only([] {
    slant::mavlink::NavDecoderConfig c;
    std::array<std::uint8_t, 32> key{};
    for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(i * 7 + 1);
    c.signing_key = key;
    return c;
  }());
  static std::int64_t t_ns = 1'000'000'000;
  t_ns += 20'000'000;
  slant::mavlink::NavBatch batch;
  for (slant::mavlink::NavDecoder* d : {&plain, &signed_only}) {
    const std::uint64_t before = d->counters().datagrams;
    const int n = d->feed(data, size, t_ns, batch);
    if (n != batch.attitude_count + batch.position_count) std::abort();
    if (d->counters().datagrams != before + 1) std::abort();
    check(batch, d->config());
  }
  return 0;
}
