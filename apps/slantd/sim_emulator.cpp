#include "sim_emulator.hpp"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace slant::daemon {

namespace {

void sleep_ms(int ms) {
  const timespec ts{0, static_cast<long>(ms) * 1'000'000};
  ::nanosleep(&ts, nullptr);
}

std::string describe_status(int status) {
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return std::string("killed by signal ") + strsignal(WTERMSIG(status));
  return "stopped";
}

}  // namespace

std::string emulator_path() {
  char self[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) return "slant-emulator";
  self[n] = '\0';
  std::string dir(self);
  const std::size_t slash = dir.rfind('/');
  return (slash == std::string::npos ? std::string(".") : dir.substr(0, slash)) + "/slant-emulator";
}

EmulatorProcess::EmulatorProcess(const std::string& exe, const std::string& scenario,
                                 const std::string& nav_to, const std::string& faults) {
  if (::access(exe.c_str(), X_OK) != 0) {
    throw std::runtime_error("--sim: " + exe + ": " + std::strerror(errno) +
                             " (slant-emulator is built and installed beside slantd)");
  }
  std::string tmpl = "/tmp/slantd-sim-XXXXXX";
  const char* tmpdir = std::getenv("TMPDIR");
  if (tmpdir && *tmpdir) tmpl = std::string(tmpdir) + "/slantd-sim-XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (!::mkdtemp(buf.data())) {
    throw std::runtime_error("--sim: cannot make a temporary directory " + tmpl + ": " +
                             std::strerror(errno));
  }
  dir_ = buf.data();
  link_ = dir_ + "/utm-30lx";
  std::vector<std::string> args = {exe, scenario, "--pty", link_, "--nav-udp", nav_to};
  if (!faults.empty()) {
    args.push_back("--faults");
    args.push_back(faults);
  }
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  const pid_t parent = ::getpid();
  // vfork, not fork: the daemon's memory is allocated and touched by now, and a
  // fork would make every page of it copy-on-write, so that the loop would
  // take a page fault on each page it writes for the first time afterwards
  // (hundreds of them in the first seconds, stalls on a virtual machine). The
  // child only makes system calls before execv.
  const pid_t pid = ::vfork();
  if (pid < 0) {
    ::rmdir(dir_.c_str());
    throw std::runtime_error(std::string("--sim: vfork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    // The emulator must not outlive the daemon, however the daemon ends.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);
    ::setpgid(0, 0);  // a Ctrl-C meant for slantd reaches the emulator through slantd
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  pid_ = pid;
  for (int waited_ms = 0; waited_ms < 5000; waited_ms += 10) {
    struct stat st{};
    if (::stat(link_.c_str(), &st) == 0) return;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      stop();
      throw std::runtime_error("--sim: " + exe + " " + describe_status(status) +
                               " before its pseudo-terminal appeared (scenario " + scenario + ")");
    }
    sleep_ms(10);
  }
  stop();
  throw std::runtime_error("--sim: " + exe + " made no pseudo-terminal at " + link_ +
                           " within 5 s");
}

EmulatorProcess::~EmulatorProcess() { stop(); }

void EmulatorProcess::stop() {
  if (pid_ > 0) {
    ::kill(pid_, SIGTERM);
    int status = 0;
    bool gone = false;
    for (int waited_ms = 0; waited_ms < 2000 && !gone; waited_ms += 10) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        gone = true;
      } else {
        sleep_ms(10);
      }
    }
    if (!gone) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &status, 0);
    }
    pid_ = -1;
  }
  if (!dir_.empty()) {
    ::unlink(link_.c_str());
    ::rmdir(dir_.c_str());
    dir_.clear();
  }
}

bool EmulatorProcess::check_exited(std::string& why) {
  if (pid_ <= 0) return false;
  int status = 0;
  if (::waitpid(pid_, &status, WNOHANG) != pid_) return false;
  pid_ = -1;
  why = describe_status(status);
  return true;
}

}  // namespace slant::daemon
