#include "slant/nav_buffer.hpp"

namespace slant {

const char* to_string(PoseStatus s) {
  switch (s) {
    case PoseStatus::kOk: return "ok";
    case PoseStatus::kNoAttitude: return "no attitude";
    case PoseStatus::kNoPosition: return "no position";
  }
  return "?";
}

namespace {
template <typename RingT>
bool push(RingT& ring, std::size_t& n, const typename std::decay_t<decltype(ring.items[0])>& s) {
  constexpr std::size_t cap = NavBuffer::kCapacity;
  if (n > 0 && s.t_ns < ring.at(n - 1).t_ns) return false;
  if (n < cap) {
    ring.items[(ring.head + n) % cap] = s;
    ++n;
  } else {
    ring.items[ring.head] = s;
    ring.head = (ring.head + 1) % cap;
  }
  return true;
}

// Index of the last sample with time <= t, or -1 when t is before all of them.
template <typename RingT>
long last_at_or_before(const RingT& ring, std::size_t n, std::int64_t t) {
  long lo = 0;
  long hi = static_cast<long>(n) - 1;
  if (n == 0 || ring.at(0).t_ns > t) return -1;
  while (lo < hi) {  // binary search: bounded by log2(capacity)
    const long mid = (lo + hi + 1) / 2;
    if (ring.at(static_cast<std::size_t>(mid)).t_ns <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}
}  // namespace

bool NavBuffer::add(const AttitudeSample& s) { return push(att_, n_att_, s); }
bool NavBuffer::add(const PositionSample& s) { return push(pos_, n_pos_, s); }

void NavBuffer::clear() {
  n_att_ = n_pos_ = 0;
  att_.head = pos_.head = 0;
}

std::int64_t NavBuffer::newest_attitude_ns() const {
  return n_att_ ? att_.at(n_att_ - 1).t_ns : INT64_MIN;
}
std::int64_t NavBuffer::newest_position_ns() const {
  return n_pos_ ? pos_.at(n_pos_ - 1).t_ns : INT64_MIN;
}

bool NavBuffer::attitude_at(std::int64_t t, Eigen::Quaterniond& q) const {
  const long i = last_at_or_before(att_, n_att_, t);
  if (i < 0) {
    if (n_att_ == 0 || att_.at(0).t_ns - t > max_gap_ns_) return false;
    q = att_.at(0).q_ned_body;
    return true;
  }
  const AttitudeSample& a = att_.at(static_cast<std::size_t>(i));
  if (static_cast<std::size_t>(i) + 1 == n_att_) {  // past the newest: hold it
    if (t - a.t_ns > max_gap_ns_) return false;
    q = a.q_ned_body;
    return true;
  }
  const AttitudeSample& b = att_.at(static_cast<std::size_t>(i) + 1);
  const std::int64_t span = b.t_ns - a.t_ns;
  if (span > max_gap_ns_) {  // a hole in the stream: use the nearer one if close enough
    const std::int64_t da = t - a.t_ns;
    const std::int64_t db = b.t_ns - t;
    if (da > max_gap_ns_ && db > max_gap_ns_) return false;
    q = da <= db ? a.q_ned_body : b.q_ned_body;
    return true;
  }
  const double f = span > 0 ? static_cast<double>(t - a.t_ns) / static_cast<double>(span) : 0.0;
  q = a.q_ned_body.slerp(f, b.q_ned_body);
  return true;
}

bool NavBuffer::position_at(std::int64_t t, Eigen::Vector3d& p, Eigen::Vector3d& v) const {
  const long i = last_at_or_before(pos_, n_pos_, t);
  const auto extrapolate = [&](const PositionSample& s) {
    const double dt = static_cast<double>(t - s.t_ns) * 1e-9;
    p = s.p_ned + s.v_ned * dt;
    v = s.v_ned;
  };
  if (i < 0) {
    if (n_pos_ == 0 || pos_.at(0).t_ns - t > max_gap_ns_) return false;
    extrapolate(pos_.at(0));
    return true;
  }
  const PositionSample& a = pos_.at(static_cast<std::size_t>(i));
  if (static_cast<std::size_t>(i) + 1 == n_pos_) {
    if (t - a.t_ns > max_gap_ns_) return false;
    extrapolate(a);
    return true;
  }
  const PositionSample& b = pos_.at(static_cast<std::size_t>(i) + 1);
  const std::int64_t span = b.t_ns - a.t_ns;
  if (span > max_gap_ns_) {
    const std::int64_t da = t - a.t_ns;
    const std::int64_t db = b.t_ns - t;
    if (da > max_gap_ns_ && db > max_gap_ns_) return false;
    extrapolate(da <= db ? a : b);
    return true;
  }
  const double f = span > 0 ? static_cast<double>(t - a.t_ns) / static_cast<double>(span) : 0.0;
  p = a.p_ned + f * (b.p_ned - a.p_ned);
  v = a.v_ned + f * (b.v_ned - a.v_ned);
  return true;
}

PoseStatus NavBuffer::pose_at(std::int64_t t_ns, Pose& out) const {
  if (!attitude_at(t_ns, out.q_ned_body)) return PoseStatus::kNoAttitude;
  if (!position_at(t_ns, out.p_ned, out.v_ned)) return PoseStatus::kNoPosition;
  return PoseStatus::kOk;
}

PoseStatus NavBuffer::pose_at(std::int64_t t_ns, Pose& out, std::int64_t attitude_offset_ns) const {
  if (!attitude_at(t_ns + attitude_offset_ns, out.q_ned_body)) return PoseStatus::kNoAttitude;
  if (!position_at(t_ns, out.p_ned, out.v_ned)) return PoseStatus::kNoPosition;
  return PoseStatus::kOk;
}

}  // namespace slant
