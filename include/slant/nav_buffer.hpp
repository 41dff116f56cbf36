#pragma once
// The recent navigation solution, kept in two fixed ring buffers (attitude and
// position arrive as separate messages at their own rates) and interpolated
// to any ray's time: slerp for attitude, linear for position. No allocation.
#include <array>
#include <cstdint>

#include "slant/nav.hpp"

namespace slant {

struct Pose {
  Eigen::Quaterniond q_ned_body = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_ned = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_ned = Eigen::Vector3d::Zero();
};

enum class PoseStatus {
  kOk,
  kNoAttitude,  // no attitude sample near the requested time
  kNoPosition,  // no position sample near the requested time
};

const char* to_string(PoseStatus s);

class NavBuffer {
 public:
  static constexpr std::size_t kCapacity = 256;  // > 5 s at 50 Hz

  // max_gap_ns: how far a sample may be from the requested time (before the
  // first, after the newest, or between two neighbours) and still be used.
  explicit NavBuffer(std::int64_t max_gap_ns = 200'000'000) : max_gap_ns_(max_gap_ns) {}

  // Samples must come in non-decreasing time; an older one is ignored (false).
  bool add(const AttitudeSample& s);
  bool add(const PositionSample& s);
  void clear();

  // Pose at host time t_ns: attitude interpolated (or held up to max_gap past
  // the newest), position interpolated (or extrapolated with its velocity).
  PoseStatus pose_at(std::int64_t t_ns, Pose& out) const;
  // The same with the attitude taken at t_ns + attitude_offset_ns: a
  // navigation whose attitude is older than its stamp by that much
  // ([pipeline] nav_time_offset_ms) describes the vehicle at t_ns there.
  PoseStatus pose_at(std::int64_t t_ns, Pose& out, std::int64_t attitude_offset_ns) const;

  bool has_attitude() const { return n_att_ > 0; }
  bool has_position() const { return n_pos_ > 0; }
  std::int64_t newest_attitude_ns() const;
  std::int64_t newest_position_ns() const;
  std::int64_t max_gap_ns() const { return max_gap_ns_; }

 private:
  template <typename Sample>
  struct Ring {
    std::array<Sample, kCapacity> items{};
    std::size_t head = 0;  // index of the oldest
    const Sample& at(std::size_t i) const { return items[(head + i) % kCapacity]; }
  };
  bool attitude_at(std::int64_t t_ns, Eigen::Quaterniond& q) const;
  bool position_at(std::int64_t t_ns, Eigen::Vector3d& p, Eigen::Vector3d& v) const;

  std::int64_t max_gap_ns_;
  Ring<AttitudeSample> att_;
  Ring<PositionSample> pos_;
  std::size_t n_att_ = 0;
  std::size_t n_pos_ = 0;
};

}  // namespace slant
