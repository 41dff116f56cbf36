#include "schedule.hpp"

#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>

namespace slant::daemon {

std::int64_t DurationStats::quantile_ns(double q) const {
  if (count_ == 0) return 0;
  // The rank of the q-quantile among count_ sorted samples (1-based).
  const auto rank = static_cast<std::uint64_t>(q * static_cast<double>(count_ - 1)) + 1;
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < bins_.size(); ++i) {
    seen += bins_[i];
    if (seen < rank) continue;
    const auto bin = static_cast<std::int64_t>(i);
    if (bin == kFineBins + kCoarseBins) return max_ns_;  // overflow: only the maximum is known
    const std::int64_t edge = bin < kFineBins
                                  ? (bin + 1) * kFineBinNs
                                  : kFineLimitNs + (bin - kFineBins + 1) * kCoarseBinNs;
    return edge < max_ns_ ? edge : max_ns_;
  }
  return max_ns_;
}

std::int64_t monotonic_now_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::int64_t thread_cpu_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

CycleTimer::CycleTimer() {
  fd_ = ::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
  if (fd_ < 0) {
    throw std::runtime_error(std::string("timerfd_create(CLOCK_MONOTONIC): ") +
                             std::strerror(errno));
  }
}

CycleTimer::~CycleTimer() {
  if (fd_ >= 0) ::close(fd_);
}

bool CycleTimer::arm(std::int64_t t_ns) {
  itimerspec spec{};
  spec.it_value.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  spec.it_value.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  if (spec.it_value.tv_sec == 0 && spec.it_value.tv_nsec == 0) spec.it_value.tv_nsec = 1;
  return ::timerfd_settime(fd_, TFD_TIMER_ABSTIME, &spec, nullptr) == 0;
}

bool CycleTimer::acknowledge() {
  std::uint64_t expirations = 0;
  return ::read(fd_, &expirations, sizeof expirations) == static_cast<ssize_t>(sizeof expirations);
}

}  // namespace slant::daemon
