#pragma once
// Running one of the project's programs from a test as a user would: in a
// shell, stdout and stderr captured to files next to the test's other output.
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace slant::test {

struct ProgramRun {
  int code = -1;  // exit status; -1 when killed by a signal
  std::string out, err;
};

inline std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

// Runs `'program' args` (args already shell-quoted by the caller); the output
// lands in capture_prefix + ".stdout" / ".stderr" and is returned.
inline ProgramRun run_program(const std::string& program, const std::string& args,
                              const std::string& capture_prefix) {
  const std::string out = capture_prefix + ".stdout", err = capture_prefix + ".stderr";
  const std::string cmd = "'" + program + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(cmd.c_str());
  ProgramRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_text(out);
  r.err = read_text(err);
  return r;
}

}  // namespace slant::test
