#pragma once
// Optional real-time set-up from [realtime]: SCHED_FIFO priority and CPU
// affinity for the calling thread, mlockall for the process. Each step that
// cannot be done is said in one line (what, why, how to grant it); the
// daemon then runs with what it has.
#include <functional>
#include <string>
#include <vector>

#include "slant/config_file.hpp"

namespace slant::daemon {

// Priority and affinity of the calling thread; returns the lines to print:
// the priority that was set, or why a step could not be done.
std::vector<std::string> apply_thread_realtime(const RealtimeConfig& rt, const char* thread_name);
// mlockall(MCL_CURRENT | MCL_FUTURE) if asked for.
std::vector<std::string> apply_memory_lock(const RealtimeConfig& rt);

// A joinable thread with a small stack (so locked memory stays small).
class Thread {
 public:
  Thread() = default;
  ~Thread() { join(); }
  Thread(const Thread&) = delete;
  Thread& operator=(const Thread&) = delete;
  // Throws std::runtime_error if the thread cannot be made (start-up). The
  // name (at most 15 characters) shows in top -H, ps -L and /proc/PID/task.
  void start(const char* name, std::function<void()> body, std::size_t stack_bytes = 1 << 20);
  void join();
  // Joins if the thread ends within timeout_ns; else detaches it and returns
  // false (a thread stuck in a system call, e.g. a write to a hung disk).
  bool join_within(std::int64_t timeout_ns);
  bool running() const { return started_; }

 private:
  static void* trampoline(void* self);
  std::function<void()> body_;
  char name_[16] = {};
  unsigned long handle_ = 0;
  bool started_ = false;
};

}  // namespace slant::daemon
