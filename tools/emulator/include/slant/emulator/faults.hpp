#pragma once
// --faults SPEC: comma-separated items, times in seconds since the emulator
// started:
//   unplug@T[:D]    the device goes away at T (pty removed / TCP closed) and comes
//                   back D s later (default 1), powered up afresh
//   corrupt=RATE    each byte sent is replaced by a random other byte with
//                   probability RATE (e.g. 1e-4)
//   stall@T         at T the stream stops silently; commands are still answered
//   hang@T[:D]      the sensor stops answering anything for D s (default 2), from
//                   the middle of the first scan it sends after T (half of it
//                   goes out), or from T + 50 ms if it sends none
//   status@T[:CC]   at T the stream stops with status CC (default 21; 50-97 is a
//                   hardware fault that only RS clears)
//   reboot@T[:D]    at T the sensor restarts: silent for D s (default 1), then up
//                   afresh on the same link (laser off, stream stopped, its clock
//                   counting from power-up again)
//   burst@T[:D]     from T for D s (default 0.1) each byte sent is damaged with
//                   probability 0.1 (on top of corrupt=)
//   reset@T         TCP: the connection is reset (RST) and the sensor waits for
//                   the next; pty: a hang-up, the device back at once
//   tm-mode         the sensor starts in time-adjust mode (QT answered 0E)
//   seed=N          seed of the corruption
#include <cstdint>
#include <string>
#include <vector>

namespace slant::emulator {

struct FaultEvent {
  enum class Kind { kUnplug, kStall, kHang, kStatus, kReboot, kBurst, kReset };
  Kind kind = Kind::kUnplug;
  double at_s = 0.0;
  double duration_s = 0.0;
  std::string status;  // kStatus
};

struct FaultPlan {
  std::vector<FaultEvent> events;  // sorted by time
  double corrupt_rate = 0.0;
  double burst_rate = 0.1;  // inside a burst@
  bool start_in_time_mode = false;
  std::uint64_t seed = 1;
};

// Throws std::invalid_argument with a message naming the bad item.
FaultPlan parse_faults(const std::string& spec);

}  // namespace slant::emulator
