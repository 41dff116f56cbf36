// libFuzzer: the MAVLink navigation input on arbitrary datagrams, with and
// without signing required. Every sample that comes out must be finite and
// within the plausibility limits; every datagram is counted exactly once.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "nav_batch_check.hpp"
#include "slant/mavlink/nav_decoder.hpp"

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
    check_nav_batch(batch, d->config());
  }
  return 0;
}
