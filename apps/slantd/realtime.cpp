#include "realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace slant::daemon {

std::vector<std::string> apply_thread_realtime(const RealtimeConfig& rt, const char* thread_name) {
  std::vector<std::string> lines;
  const std::string who = std::string("realtime (") + thread_name + " thread): ";
  if (rt.fifo_priority > 0) {
    sched_param param{};
    param.sched_priority = rt.fifo_priority;
    const int e = ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &param);
    if (e != 0) {
      rlimit lim{};
      ::getrlimit(RLIMIT_RTPRIO, &lim);
      lines.push_back(who + "SCHED_FIFO priority " + std::to_string(rt.fifo_priority) +
                      " not set: " + std::strerror(e) + " (RLIMIT_RTPRIO is " +
                      (lim.rlim_cur == RLIM_INFINITY ? std::string("unlimited")
                                                     : std::to_string(lim.rlim_cur)) +
                      "; grant CAP_SYS_NICE or LimitRTPRIO, as slantd.service does); "
                      "running with normal scheduling");
    } else {
      lines.push_back(who + "SCHED_FIFO priority " + std::to_string(rt.fifo_priority));
    }
  }
  if (rt.cpu >= 0) {
    const long n_cpus = ::sysconf(_SC_NPROCESSORS_ONLN);
    if (rt.cpu >= n_cpus || rt.cpu >= CPU_SETSIZE) {
      lines.push_back(who + "cpu " + std::to_string(rt.cpu) + " not used: this machine has " +
                      std::to_string(n_cpus) + " CPUs (0.." + std::to_string(n_cpus - 1) +
                      "); running on any CPU");
    } else {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(static_cast<std::size_t>(rt.cpu), &set);
      const int e = ::pthread_setaffinity_np(::pthread_self(), sizeof set, &set);
      if (e != 0) {
        lines.push_back(who + "pinning to cpu " + std::to_string(rt.cpu) + " failed: " +
                        std::strerror(e) + "; running on any CPU");
      } else {
        lines.push_back(who + "pinned to CPU " + std::to_string(rt.cpu));
      }
    }
  }
  return lines;
}

std::vector<std::string> apply_memory_lock(const RealtimeConfig& rt) {
  std::vector<std::string> lines;
  if (!rt.lock_memory) return lines;
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    const int e = errno;
    rlimit lim{};
    ::getrlimit(RLIMIT_MEMLOCK, &lim);
    lines.push_back(std::string("realtime: mlockall failed: ") + std::strerror(e) +
                    " (RLIMIT_MEMLOCK is " +
                    (lim.rlim_cur == RLIM_INFINITY ? std::string("unlimited")
                                                   : std::to_string(lim.rlim_cur / 1024) + " KiB") +
                    "; grant CAP_IPC_LOCK or LimitMEMLOCK=infinity, as slantd.service does); "
                    "memory may be paged out");
  }
  return lines;
}

void Thread::start(const char* name, std::function<void()> body, std::size_t stack_bytes) {
  body_ = std::move(body);
  std::snprintf(name_, sizeof name_, "%s", name);
  pthread_attr_t attr;
  ::pthread_attr_init(&attr);
  ::pthread_attr_setstacksize(&attr, stack_bytes);
  pthread_t t{};
  const int e = ::pthread_create(&t, &attr, &Thread::trampoline, this);
  ::pthread_attr_destroy(&attr);
  if (e != 0) throw std::runtime_error(std::string("pthread_create: ") + std::strerror(e));
  handle_ = static_cast<unsigned long>(t);
  started_ = true;
}

void Thread::join() {
  if (!started_) return;
  ::pthread_join(static_cast<pthread_t>(handle_), nullptr);
  started_ = false;
}

bool Thread::join_within(std::int64_t timeout_ns) {
  if (!started_) return true;
  timespec deadline{};
  ::clock_gettime(CLOCK_REALTIME, &deadline);  // pthread_timedjoin_np's clock
  const std::int64_t ns = deadline.tv_nsec + timeout_ns;
  deadline.tv_sec += static_cast<time_t>(ns / 1'000'000'000);
  deadline.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  const int r = ::pthread_timedjoin_np(static_cast<pthread_t>(handle_), nullptr, &deadline);
  if (r != 0) ::pthread_detach(static_cast<pthread_t>(handle_));
  started_ = false;
  return r == 0;
}

void* Thread::trampoline(void* self) {
  auto* t = static_cast<Thread*>(self);
  ::pthread_setname_np(::pthread_self(), t->name_);
  t->body_();
  return nullptr;
}

}  // namespace slant::daemon
