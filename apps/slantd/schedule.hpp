#pragma once
// The fixed-rate schedule of the daemon's loop: absolute deadlines
// t0 + k * period on CLOCK_MONOTONIC. A cycle whose work is not done when the
// next deadline comes has missed it; the schedule then skips ahead to the
// first deadline still in the future (never bunching cycles up to catch up)
// and counts every deadline it skipped. Pure arithmetic on times given by
// the caller; the waiting itself is the caller's (CycleTimer).
#include <array>
#include <cstdint>

namespace slant::daemon {

class FixedRateSchedule {
 public:
  explicit FixedRateSchedule(std::int64_t period_ns) : period_ns_(period_ns) {}

  // The first cycle is due at t0_ns.
  void start(std::int64_t t0_ns) {
    t0_ns_ = t0_ns;
    index_ = 0;
  }
  std::int64_t period_ns() const { return period_ns_; }
  // When the cycle to run next is due.
  std::int64_t deadline_ns() const { return t0_ns_ + index_ * period_ns_; }
  std::int64_t index() const { return index_; }

  // The cycle due at deadline_ns() ended at end_ns. Moves to the next
  // deadline after end_ns; returns how many deadlines were missed (0 when the
  // cycle ended in time).
  std::int64_t finish_cycle(std::int64_t end_ns) {
    ++cycles_;
    ++index_;
    std::int64_t missed = 0;
    if (end_ns > deadline_ns()) {
      // Every deadline at or before end_ns is gone: the next cycle runs at
      // the first one after it.
      missed = (end_ns - t0_ns_) / period_ns_ - index_ + 1;
      index_ += missed;
    }
    missed_ += missed;
    if (missed > 0) ++late_cycles_;
    return missed;
  }

  std::uint64_t cycles() const { return cycles_; }
  // Deadlines skipped in total, and cycles that caused a skip.
  std::uint64_t missed_deadlines() const { return static_cast<std::uint64_t>(missed_); }
  std::uint64_t late_cycles() const { return late_cycles_; }

 private:
  std::int64_t period_ns_;
  std::int64_t t0_ns_ = 0;
  std::int64_t index_ = 0;
  std::uint64_t cycles_ = 0;
  std::int64_t missed_ = 0;
  std::uint64_t late_cycles_ = 0;
};

// Distribution of durations (wake-up latency, cycle time) in a fixed
// histogram: 1 µs bins up to 20 ms, 1 ms bins up to 1 s, one overflow bin,
// exact maximum.
class DurationStats {
 public:
  static constexpr int kFineBins = 20000;
  static constexpr std::int64_t kFineBinNs = 1000;
  static constexpr int kCoarseBins = 980;
  static constexpr std::int64_t kCoarseBinNs = 1'000'000;
  static constexpr std::int64_t kFineLimitNs = kFineBins * kFineBinNs;

  void add(std::int64_t ns) {
    if (ns < 0) ns = 0;
    std::int64_t bin = ns < kFineLimitNs ? ns / kFineBinNs
                                         : kFineBins + (ns - kFineLimitNs) / kCoarseBinNs;
    if (bin > kFineBins + kCoarseBins) bin = kFineBins + kCoarseBins;
    ++bins_[static_cast<std::size_t>(bin)];
    ++count_;
    last_ns_ = ns;
    if (ns > max_ns_) max_ns_ = ns;
    sum_ns_ += ns;
  }
  std::uint64_t count() const { return count_; }
  std::int64_t last_ns() const { return last_ns_; }
  std::int64_t max_ns() const { return max_ns_; }
  double mean_ns() const {
    return count_ ? static_cast<double>(sum_ns_) / static_cast<double>(count_) : 0.0;
  }
  // Upper edge of the bin holding quantile q (0..1), at most the maximum;
  // 0 when empty.
  std::int64_t quantile_ns(double q) const;

 private:
  std::array<std::uint32_t, kFineBins + kCoarseBins + 1> bins_{};
  std::uint64_t count_ = 0;
  std::int64_t last_ns_ = 0;
  std::int64_t max_ns_ = 0;
  std::int64_t sum_ns_ = 0;
};

// Waits for absolute deadlines on CLOCK_MONOTONIC with a timerfd, so the
// loop can wait for the deadline and for its sockets in one ppoll().
class CycleTimer {
 public:
  CycleTimer();  // throws std::runtime_error if no timerfd can be made (start-up)
  ~CycleTimer();
  CycleTimer(const CycleTimer&) = delete;
  CycleTimer& operator=(const CycleTimer&) = delete;

  // Arms the timer to fire at t_ns (absolute, CLOCK_MONOTONIC).
  bool arm(std::int64_t t_ns);
  // Clears a fired timer (after ppoll said the fd is readable); true if it had fired.
  bool acknowledge();
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
};

std::int64_t monotonic_now_ns();
// CPU time of the calling thread [ns] (what a cycle cost, preemption left out).
std::int64_t thread_cpu_ns();

}  // namespace slant::daemon
