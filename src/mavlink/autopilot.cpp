#include "slant/mavlink/autopilot.hpp"

#include <algorithm>
#include <cmath>

#include "slant/mavlink/messages.hpp"

namespace slant::mavlink {

// --- TimeSync

void TimeSync::reset() {
  count_ = next_ = 0;
  fit_samples_ = 0;
  last_tc1_ = 0;
  pending_.fill(0);
  spread_ns_ = rtt_ns_ = rtt_min_ns_ = 0;
  drift_ = 0.0;
}

bool TimeSync::request_due(std::int64_t now_ns) const {
  if (!requested_) return true;
  const std::int64_t every = count_ < kWindow / 4 ? fast_interval_ns : interval_ns;
  return now_ns - last_request_ns_ >= every;
}

std::int64_t TimeSync::make_request(std::int64_t now_ns) {
  // ts1 must be non-zero and unique: the host clock in ns is both.
  const std::int64_t ts1 = std::max<std::int64_t>(1, now_ns);
  pending_[static_cast<std::size_t>(pending_next_)] = ts1;
  pending_next_ = (pending_next_ + 1) % static_cast<int>(pending_.size());
  last_request_ns_ = now_ns;
  requested_ = true;
  ++requests_;
  return ts1;
}

bool TimeSync::on_answer(std::int64_t tc1_ns, std::int64_t ts1_ns, std::int64_t now_ns) {
  auto it = std::find(pending_.begin(), pending_.end(), ts1_ns);
  if (tc1_ns <= 0 || ts1_ns == 0 || it == pending_.end() || now_ns < ts1_ns) return false;
  *it = 0;  // answered
  if (count_ > 0 && tc1_ns < last_tc1_) {
    // The autopilot's clock ran backwards: it rebooted.
    count_ = next_ = 0;
    fit_samples_ = 0;
    ++resets_;
  }
  last_tc1_ = tc1_ns;
  Sample& s = window_[static_cast<std::size_t>(next_)];
  s.t_ns = now_ns;
  s.rtt_ns = now_ns - ts1_ns;
  s.offset_ns = ts1_ns + s.rtt_ns / 2 - tc1_ns;
  next_ = (next_ + 1) % kWindow;
  count_ = std::min(count_ + 1, kWindow);
  ++answers_;
  fit();
  return true;
}

void TimeSync::fit() {
  std::array<std::int64_t, kWindow> rtts{};
  for (int i = 0; i < count_; ++i) rtts[static_cast<std::size_t>(i)] = window_[static_cast<std::size_t>(i)].rtt_ns;
  std::sort(rtts.begin(), rtts.begin() + count_);
  rtt_min_ns_ = rtts[0];
  rtt_ns_ = rtts[static_cast<std::size_t>(count_ / 2)];
  // The quicker half of the older and of the newer half of the window: the
  // quickest round trips are the truest, and taking them from both halves
  // keeps the fit's time span. (A plain quicker half can be all of the
  // first, quick requests of a second after a boot: no span to see drift.)
  const int oldest = (next_ - count_ + kWindow) % kWindow;
  const int older_count = count_ / 2;
  std::array<bool, kWindow> chosen{};
  for (int half = 0; half < 2; ++half) {
    const int first = half == 0 ? 0 : older_count;
    const int size = half == 0 ? older_count : count_ - older_count;
    if (size == 0) continue;
    for (int k = 0; k < size; ++k)
      rtts[static_cast<std::size_t>(k)] = window_[static_cast<std::size_t>((oldest + first + k) % kWindow)].rtt_ns;
    std::sort(rtts.begin(), rtts.begin() + size);
    const std::int64_t limit = rtts[static_cast<std::size_t>((size - 1) / 2)];
    int taken = 0;  // ties at the limit: no more than the half's quicker half
    for (int k = 0; k < size && taken < (size + 1) / 2; ++k) {
      const auto index = static_cast<std::size_t>((oldest + first + k) % kWindow);
      if (window_[index].rtt_ns > limit) continue;
      chosen[index] = true;
      ++taken;
    }
  }
  // Least squares o = a + b (t − t_ref), t_ref the newest sample's time.
  const auto newest_index = static_cast<std::size_t>((next_ + kWindow - 1) % kWindow);
  const std::int64_t newest = window_[newest_index].t_ns;
  const double o_ref = static_cast<double>(window_[newest_index].offset_ns);
  double n = 0, st = 0, so = 0, stt = 0, sto = 0;
  for (int i = 0; i < count_; ++i) {
    if (!chosen[static_cast<std::size_t>(i)]) continue;
    const Sample& s = window_[static_cast<std::size_t>(i)];
    const double t = static_cast<double>(s.t_ns - newest);
    const double o = static_cast<double>(s.offset_ns) - o_ref;
    n += 1;
    st += t;
    so += o;
    stt += t * t;
    sto += t * o;
  }
  const double var_t = stt / n - (st / n) * (st / n);
  // Drift only from samples spread enough in time to show it (1 s rms).
  double b = 0.0;
  if (n >= 4 && var_t > 1e18) b = (sto / n - (st / n) * (so / n)) / var_t;
  const double a = so / n - b * st / n;
  double ss = 0;
  for (int i = 0; i < count_; ++i) {
    if (!chosen[static_cast<std::size_t>(i)]) continue;
    const Sample& s = window_[static_cast<std::size_t>(i)];
    const double r = static_cast<double>(s.offset_ns) - o_ref - (a + b * static_cast<double>(s.t_ns - newest));
    ss += r * r;
  }
  spread_ns_ = static_cast<std::int64_t>(std::llround(std::sqrt(ss / n)));
  t_ref_ = newest;
  offset_ref_ = o_ref + a;
  drift_ = b;
  fit_samples_ = static_cast<int>(n);
}

std::int64_t TimeSync::offset_at(std::int64_t t_ns) const {
  return static_cast<std::int64_t>(
      std::llround(offset_ref_ + drift_ * static_cast<double>(t_ns - t_ref_)));
}

// --- StreamRequester

StreamRequester::StreamRequester(double rate_hz, std::uint8_t target_system,
                                 std::uint8_t target_component)
    : interval_us_(static_cast<float>(std::round(1e6 / std::max(0.1, rate_hz)))),
      target_system_(target_system),
      target_component_(target_component) {
  streams_[0].msgid = kMsgIdAttitudeQuaternion;
  streams_[1].msgid = kMsgIdLocalPositionNed;
}

void StreamRequester::rebooted() {
  ++reboots_;
  for (Stream& s : streams_) {
    s.last_seen_ns = -1;
    s.last_request_ns = -1;
    s.acked = false;
  }
  boot_ms_seen_ = false;
}

void StreamRequester::on_heartbeat(std::int64_t now_ns) {
  if (last_heartbeat_ns_ >= 0 && now_ns - last_heartbeat_ns_ > heartbeat_silence_ns) rebooted();
  last_heartbeat_ns_ = now_ns;
}

void StreamRequester::on_message(std::uint32_t msgid, std::uint32_t time_boot_ms,
                                 std::int64_t now_ns) {
  int i = -1;
  if (msgid == kMsgIdAttitude || msgid == kMsgIdAttitudeQuaternion) i = 0;
  if (msgid == kMsgIdLocalPositionNed) i = 1;
  if (i < 0) return;
  // time_boot_ms backwards by more than a second: the autopilot restarted.
  if (boot_ms_seen_ && time_boot_ms + 1000u < last_boot_ms_) rebooted();
  boot_ms_seen_ = true;
  last_boot_ms_ = time_boot_ms;
  Stream& s = streams_[static_cast<std::size_t>(i)];
  s.last_seen_ns = now_ns;
  ++s.seen;
}

void StreamRequester::on_command_ack(std::uint16_t command, std::uint8_t result,
                                     std::int64_t now_ns) {
  (void)now_ns;
  if (command != kMavCmdSetMessageInterval) return;
  ++acks_;
  // The answer is to the stream asked last (one request in flight at a time).
  Stream* last = nullptr;
  for (Stream& s : streams_) {
    if (s.last_request_ns >= 0 && (!last || s.last_request_ns > last->last_request_ns)) last = &s;
  }
  if (!last) return;
  if (result == kMavResultAccepted) {
    last->acked = true;
    return;
  }
  ++last->refused;
  if (last->msgid == kMsgIdAttitudeQuaternion) {
    last->msgid = kMsgIdAttitude;  // ask for the Euler form instead
    last->last_request_ns = -1;
  }
}

bool StreamRequester::next_request(std::int64_t now_ns, Request& out) {
  // One request per 100 ms at most, so each ACK can be told apart.
  for (const Stream& s : streams_) {
    if (s.last_request_ns >= 0 && now_ns - s.last_request_ns < 100'000'000) return false;
  }
  for (Stream& s : streams_) {
    const bool arriving = s.last_seen_ns >= 0 && now_ns - s.last_seen_ns <= stale_ns;
    if (arriving) continue;
    const std::int64_t wait = s.acked ? acked_retry_ns : retry_ns;
    if (s.last_request_ns >= 0 && now_ns - s.last_request_ns < wait) continue;
    s.last_request_ns = now_ns;
    s.acked = false;
    ++s.requests;
    out.msgid = s.msgid;
    out.interval_us = interval_us_;
    return true;
  }
  return false;
}

bool StreamRequester::streaming(std::int64_t now_ns) const {
  for (const Stream& s : streams_) {
    if (s.last_seen_ns < 0 || now_ns - s.last_seen_ns > stale_ns) return false;
  }
  return true;
}

}  // namespace slant::mavlink
