#include "slant/mavlink/clock_mapper.hpp"

#include <algorithm>
#include <limits>

namespace slant::mavlink {

BootClockMapper::BootClockMapper(const ClockMapperConfig& config)
    : config_(config), bucket_ns_(std::max<std::int64_t>(1, config.window_ns / kBuckets)) {}

void BootClockMapper::reset() {
  buckets_.fill(Bucket{});
  offset_ns_ = 0;
  last_boot_ms_ = 0;
  samples_ = 0;
}

std::int64_t BootClockMapper::map(std::int64_t arrival_ns, std::uint32_t time_boot_ms) {
  if (samples_ > 0 &&
      static_cast<std::int64_t>(time_boot_ms) + config_.reboot_jump_ms <
          static_cast<std::int64_t>(last_boot_ms_)) {
    reset();
    ++resets_;
  }
  const std::int64_t boot_ns = static_cast<std::int64_t>(time_boot_ms) * 1'000'000;
  const std::int64_t candidate = arrival_ns - boot_ns;
  // Floor division and a non-negative slot, so that negative times work too.
  const std::int64_t index =
      arrival_ns >= 0 ? arrival_ns / bucket_ns_ : -((-arrival_ns + bucket_ns_ - 1) / bucket_ns_);
  const std::int64_t slot = ((index % kBuckets) + kBuckets) % kBuckets;

  Bucket& bucket = buckets_[static_cast<std::size_t>(slot)];
  if (!bucket.used || bucket.index != index) {
    bucket.used = true;
    bucket.index = index;
    bucket.min_offset_ns = candidate;
  } else {
    bucket.min_offset_ns = std::min(bucket.min_offset_ns, candidate);
  }
  std::int64_t best = std::numeric_limits<std::int64_t>::max();
  for (const Bucket& b : buckets_) {
    if (b.used && b.index > index - kBuckets && b.index <= index) {
      best = std::min(best, b.min_offset_ns);
    }
  }
  offset_ns_ = best;
  if (samples_ == 0 || time_boot_ms > last_boot_ms_) last_boot_ms_ = time_boot_ms;
  ++samples_;
  return boot_ns + offset_ns_ - config_.latency_ns;
}

}  // namespace slant::mavlink
