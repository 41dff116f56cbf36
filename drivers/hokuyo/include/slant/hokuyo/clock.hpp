#pragma once
// Sensor time -> host time. The UTM-30LX stamps each scan with a 24-bit
// millisecond counter of its own clock (which drifts, < 100 ppm). The offset is
// measured with TM1 round trips before streaming, then tracked while streaming
// from the lower envelope of (host arrival - sensor time): the scans that arrive
// with the least delay lie on a line whose slope is the drift.
// Pure computation, fixed-size state, no I/O: testable faster than real time.
#include <array>
#include <cstddef>
#include <cstdint>

namespace slant::hokuyo {

// 24-bit counter (wraps every 4.66 h) -> continuous milliseconds. Small steps
// backwards (a late TM1 against a scan) stay backwards, they are not a wrap.
class SensorTimeUnwrapper {
 public:
  std::int64_t unwrap(std::uint32_t raw_ms);
  void reset() { started_ = false; }

 private:
  bool started_ = false;
  std::uint32_t last_raw_ = 0;
  std::int64_t last_ = 0;
};

// TM1 round trips: host send and receive times around one sensor reading.
class ClockSync {
 public:
  static constexpr int kMaxSamples = 32;
  // Round trips longer than the shortest + this are not trusted.
  static constexpr std::int64_t kRoundTripSlackNs = 2'000'000;

  void clear() { n_ = 0; }
  // sensor_ms: unwrapped TM1 reading. Samples beyond kMaxSamples are dropped.
  void add(std::int64_t host_send_ns, std::int64_t host_recv_ns, std::int64_t sensor_ms);
  int samples() const { return n_; }
  // host_ns = sensor_ms * 1e6 + offset: median over the trusted round trips, taking
  // the reading at the middle of the round trip and half a millisecond into the
  // counter's tick. False if no round trip is short enough (max_round_trip_ns).
  bool offset_ns(std::int64_t max_round_trip_ns, std::int64_t& offset, int* used = nullptr,
                 std::int64_t* shortest_round_trip_ns = nullptr) const;

 private:
  struct Sample {
    std::int64_t round_trip_ns;
    std::int64_t offset_ns;
  };
  std::array<Sample, kMaxSamples> samples_{};
  int n_ = 0;
};

// Tracks the offset while streaming.
class ScanClock {
 public:
  static constexpr std::int64_t kBucketMs = 1000;  // one envelope point per second
  static constexpr int kBuckets = 30;              // fitted window: 30 s
  static constexpr int kMinBucketsToAnchor = 5;    // fit used for the anchor after 5 s

  // sync_offset_ns from ClockSync if has_sync; else latency_ns is the assumed delay
  // from a scan's timestamp to its arrival at the host (sweep + transfer).
  void start(bool has_sync, std::int64_t sync_offset_ns, std::int64_t sync_sensor_ms,
             std::int64_t latency_ns);
  // One scan: its unwrapped timestamp and when its last byte reached the host.
  void add_scan(std::int64_t sensor_ms, std::int64_t arrival_ns);
  // Host time at which the sensor counter turned to sensor_ms.
  std::int64_t host_time_ns(std::int64_t sensor_ms) const;
  // Host time of an event the counter stamped sensor_ms: it happened somewhere
  // within that millisecond, so half a tick later (error within +-0.5 ms).
  std::int64_t event_time_ns(std::int64_t sensor_ms) const {
    return host_time_ns(sensor_ms) + kHalfTickNs;
  }
  static constexpr std::int64_t kHalfTickNs = 500'000;
  // Sensor clock rate error estimate [ppm]; 0 until two envelope points exist.
  // (A fast sensor clock makes arrival - sensor time fall: slope -ppm ns per ms.)
  double drift_ppm() const { return -slope_ns_per_ms_; }
  bool started() const { return started_; }
  // Current estimate of host - sensor at sensor_ms [ns].
  std::int64_t offset_ns(std::int64_t sensor_ms) const {
    return host_time_ns(sensor_ms) - sensor_ms * 1'000'000;
  }

 private:
  struct Point {
    std::int64_t x_ms;  // sensor time of the least delayed scan of the bucket
    std::int64_t y_ns;  // its arrival - sensor time
  };
  void close_bucket();
  void fit();
  std::int64_t envelope_at(std::int64_t x_ms) const;

  bool started_ = false;
  bool has_sync_ = false;
  std::int64_t sync_offset_ns_ = 0;
  std::int64_t sync_sensor_ms_ = 0;
  std::int64_t latency_ns_ = 0;  // envelope minus offset, fixed when anchored
  bool anchored_ = false;

  std::array<Point, kBuckets> points_{};
  int n_points_ = 0;
  int next_point_ = 0;
  bool bucket_open_ = false;
  std::int64_t bucket_start_ms_ = 0;
  Point bucket_min_{};

  bool have_fit_ = false;
  std::int64_t x_ref_ms_ = 0;
  std::int64_t y_ref_ns_ = 0;
  double intercept_ns_ = 0.0;  // envelope at x_ref, relative to y_ref
  double slope_ns_per_ms_ = 0.0;
};

}  // namespace slant::hokuyo
