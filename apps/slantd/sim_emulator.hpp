#pragma once
// --sim: the real daemon against slant-emulator, started as a child process
// from slantd's own bin directory: a simulated UTM-30LX on a pseudo-terminal
// (a symlink in a private temporary directory) and the simulated navigation
// sent as MAVLink to the daemon's navigation port over loopback UDP.
#include <sys/types.h>

#include <cstdint>
#include <string>

namespace slant::daemon {

// Where slant-emulator is: next to the running executable.
std::string emulator_path();

class EmulatorProcess {
 public:
  // Starts `exe SCENARIO --pty LINK --nav-udp NAV_TO [--faults F]`
  // and waits (up to 5 s) for LINK to appear. Throws std::runtime_error with
  // one line (the emulator's own complaint is on stderr above it).
  EmulatorProcess(const std::string& exe, const std::string& scenario, const std::string& nav_to,
                  const std::string& faults);
  ~EmulatorProcess();  // stop()
  EmulatorProcess(const EmulatorProcess&) = delete;
  EmulatorProcess& operator=(const EmulatorProcess&) = delete;

  const std::string& link() const { return link_; }
  // SIGTERM, then SIGKILL after 2 s; removes the temporary directory.
  void stop();
  // True (once) if the emulator has exited on its own; `why` says how.
  bool check_exited(std::string& why);

 private:
  pid_t pid_ = -1;
  std::string dir_;
  std::string link_;
};

}  // namespace slant::daemon
