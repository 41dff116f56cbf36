#include "slant/hokuyo/clock.hpp"

#include <algorithm>
#include <cmath>

namespace slant::hokuyo {

std::int64_t SensorTimeUnwrapper::unwrap(std::uint32_t raw_ms) {
  constexpr std::uint32_t kMask = 0xFFFFFF;
  raw_ms &= kMask;
  if (!started_) {
    started_ = true;
    last_raw_ = raw_ms;
    last_ = raw_ms;
    return last_;
  }
  // Signed distance on the 24-bit circle.
  std::int64_t delta = static_cast<std::int64_t>((raw_ms - last_raw_) & kMask);
  if (delta >= (1 << 23)) delta -= (1 << 24);
  last_raw_ = raw_ms;
  last_ += delta;
  return last_;
}

void ClockSync::add(std::int64_t host_send_ns, std::int64_t host_recv_ns, std::int64_t sensor_ms) {
  if (n_ == kMaxSamples || host_recv_ns < host_send_ns) return;
  const std::int64_t mid = host_send_ns + (host_recv_ns - host_send_ns) / 2;
  // The counter read sensor_ms somewhere in [sensor_ms, sensor_ms + 1): take the middle.
  samples_[static_cast<std::size_t>(n_++)] = {host_recv_ns - host_send_ns,
                                              mid - (sensor_ms * 1'000'000 + 500'000)};
}

bool ClockSync::offset_ns(std::int64_t max_round_trip_ns, std::int64_t& offset, int* used,
                          std::int64_t* shortest_round_trip_ns) const {
  if (n_ == 0) return false;
  std::int64_t shortest = samples_[0].round_trip_ns;
  for (int i = 1; i < n_; ++i) shortest = std::min(shortest, samples_[static_cast<std::size_t>(i)].round_trip_ns);
  if (shortest_round_trip_ns) *shortest_round_trip_ns = shortest;
  const std::int64_t limit = std::min(max_round_trip_ns, shortest + kRoundTripSlackNs);
  std::array<std::int64_t, kMaxSamples> kept{};
  std::size_t k = 0;
  for (int i = 0; i < n_; ++i) {
    const Sample& s = samples_[static_cast<std::size_t>(i)];
    if (s.round_trip_ns <= limit) kept[k++] = s.offset_ns;
  }
  if (k == 0) return false;
  std::sort(kept.begin(), kept.begin() + static_cast<std::ptrdiff_t>(k));
  offset = k % 2 == 1 ? kept[k / 2] : (kept[k / 2 - 1] + kept[k / 2]) / 2;
  if (used) *used = static_cast<int>(k);
  return true;
}

void ScanClock::start(bool has_sync, std::int64_t sync_offset_ns, std::int64_t sync_sensor_ms,
                      std::int64_t latency_ns) {
  *this = ScanClock{};
  started_ = true;
  has_sync_ = has_sync;
  sync_offset_ns_ = sync_offset_ns;
  sync_sensor_ms_ = sync_sensor_ms;
  // Without sync the envelope already holds the counter's sub-millisecond phase;
  // event_time_ns() adds half a tick, taken back here.
  latency_ns_ = has_sync ? latency_ns : latency_ns + kHalfTickNs;
}

void ScanClock::add_scan(std::int64_t sensor_ms, std::int64_t arrival_ns) {
  const Point p{sensor_ms, arrival_ns - sensor_ms * 1'000'000};
  if (bucket_open_ && sensor_ms - bucket_start_ms_ >= kBucketMs) close_bucket();
  if (!bucket_open_) {
    bucket_open_ = true;
    bucket_start_ms_ = sensor_ms;
    bucket_min_ = p;
  } else if (p.y_ns < bucket_min_.y_ns) {
    bucket_min_ = p;
  }
  if (!has_sync_) anchored_ = true;  // the assumed latency is the anchor
}

void ScanClock::close_bucket() {
  points_[static_cast<std::size_t>(next_point_)] = bucket_min_;
  next_point_ = (next_point_ + 1) % kBuckets;
  n_points_ = std::min(n_points_ + 1, kBuckets);
  bucket_open_ = false;
  fit();
  if (has_sync_ && !anchored_ && n_points_ >= kMinBucketsToAnchor) {
    // The envelope at the moment of the TM1 sync, minus the offset measured then,
    // is the fixed delay from timestamp to arrival.
    latency_ns_ = envelope_at(sync_sensor_ms_) - sync_offset_ns_;
    anchored_ = true;
  }
}

// Robust line through the envelope points: Theil-Sen (median of pairwise
// slopes) first, so that buckets in which every scan was late (a stalled host)
// cannot pull it; then least squares over the points close above or below it.
void ScanClock::fit() {
  if (n_points_ == 0) return;
  const Point& newest = points_[static_cast<std::size_t>((next_point_ + kBuckets - 1) % kBuckets)];
  x_ref_ms_ = newest.x_ms;
  y_ref_ns_ = newest.y_ns;  // centred sums keep double precision at host epochs
  std::array<double, kBuckets> xs{}, ys{};
  const auto n = static_cast<std::size_t>(n_points_);
  for (std::size_t i = 0; i < n; ++i) {
    xs[i] = static_cast<double>(points_[i].x_ms - x_ref_ms_);
    ys[i] = static_cast<double>(points_[i].y_ns - y_ref_ns_);
  }
  std::array<double, kBuckets*(kBuckets - 1) / 2> slopes{};
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      if (xs[j] != xs[i]) slopes[k++] = (ys[j] - ys[i]) / (xs[j] - xs[i]);
    }
  }
  double b = 0.0;
  if (k > 0) {
    auto mid = slopes.begin() + static_cast<std::ptrdiff_t>(k / 2);
    std::nth_element(slopes.begin(), mid, slopes.begin() + static_cast<std::ptrdiff_t>(k));
    b = *mid;
  }
  std::array<double, kBuckets> res{};
  for (std::size_t i = 0; i < n; ++i) res[i] = ys[i] - b * xs[i];
  auto mid = res.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(res.begin(), mid, res.begin() + static_cast<std::ptrdiff_t>(n));
  double a = *mid;

  constexpr double kInlierNs = 300'000.0;
  double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (std::fabs(ys[i] - (a + b * xs[i])) > kInlierNs) continue;
    sw += 1;
    sx += xs[i];
    sy += ys[i];
    sxx += xs[i] * xs[i];
    sxy += xs[i] * ys[i];
  }
  const double det = sw * sxx - sx * sx;
  if (sw >= 3 && det > 1e-9) {
    b = (sw * sxy - sx * sy) / det;
    a = (sy - b * sx) / sw;
  } else if (sw >= 1 && n < 2) {
    a = sy / sw;
  }
  intercept_ns_ = a;
  slope_ns_per_ms_ = b;
  have_fit_ = true;
}

std::int64_t ScanClock::envelope_at(std::int64_t x_ms) const {
  return y_ref_ns_ +
         std::llround(intercept_ns_ + slope_ns_per_ms_ * static_cast<double>(x_ms - x_ref_ms_));
}

std::int64_t ScanClock::host_time_ns(std::int64_t sensor_ms) const {
  const std::int64_t sensor_ns = sensor_ms * 1'000'000;
  if (has_sync_ && !anchored_) {
    // First seconds: the TM1 offset, carried forward with the drift seen so far.
    const double drift = have_fit_ && n_points_ >= 2 ? slope_ns_per_ms_ : 0.0;
    return sensor_ns + sync_offset_ns_ +
           std::llround(drift * static_cast<double>(sensor_ms - sync_sensor_ms_));
  }
  if (!have_fit_) {
    // No complete bucket yet (no sync): the open bucket's least delay.
    const std::int64_t y = bucket_open_ ? bucket_min_.y_ns : 0;
    return sensor_ns + y - latency_ns_;
  }
  return sensor_ns + envelope_at(sensor_ms) - latency_ns_;
}

}  // namespace slant::hokuyo
