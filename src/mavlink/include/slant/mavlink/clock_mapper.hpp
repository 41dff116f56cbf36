#pragma once
// Maps an autopilot's time_boot_ms onto the host's monotonic clock.
//
// Each sample gives an offset candidate o = arrival_ns − time_boot_ms·1e6: the
// host time of the autopilot's boot, plus this datagram's transport delay.
// Delays are never negative, so the smallest candidate seen recently is the
// best estimate of the boot time plus the *least* delay; the mapper keeps the
// minimum over a sliding window (default 10 s; it tracks clock drift between
// the two clocks at the window's pace). The mapped time is
//
//   t_ns = time_boot_ms·1e6 + min_window(o) − latency_ns
//
// i.e. the host time at which the autopilot took the sample, assuming the
// least-delayed datagram of the window took `latency_ns` (default 0: then
// t_ns is the sample time plus the link's minimum latency, and never later
// than the arrival). Jitter and queueing delays therefore do not move t_ns.
// A jump of time_boot_ms backwards by more than `reboot_jump_ms` is a reboot
// of the autopilot: the window restarts. Fixed memory, O(kBuckets) per sample.
#include <array>
#include <cstdint>

namespace slant::mavlink {

struct ClockMapperConfig {
  std::int64_t window_ns = 10'000'000'000;  // minimum over about this long
  std::int64_t latency_ns = 0;              // known one-way latency to subtract
  std::int64_t reboot_jump_ms = 1000;       // backwards jump that means a reboot
};

class BootClockMapper {
 public:
  static constexpr int kBuckets = 10;  // the window is kept as 10 per-bucket minima

  explicit BootClockMapper(const ClockMapperConfig& config = {});

  // Host time [ns] of an autopilot sample stamped `time_boot_ms` that arrived
  // at host time `arrival_ns`.
  std::int64_t map(std::int64_t arrival_ns, std::uint32_t time_boot_ms);
  void reset();

  bool has_offset() const { return samples_ > 0; }
  std::int64_t offset_ns() const { return offset_ns_; }  // current minimum
  std::uint64_t resets() const { return resets_; }       // reboots detected

 private:
  struct Bucket {
    bool used = false;
    std::int64_t index = 0;  // floor(arrival_ns / bucket width)
    std::int64_t min_offset_ns = 0;
  };
  ClockMapperConfig config_;
  std::int64_t bucket_ns_;
  std::array<Bucket, kBuckets> buckets_{};
  std::int64_t offset_ns_ = 0;
  std::uint32_t last_boot_ms_ = 0;
  std::uint64_t samples_ = 0;
  std::uint64_t resets_ = 0;
};

}  // namespace slant::mavlink
