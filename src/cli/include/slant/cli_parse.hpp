#pragma once
// Command-line parsing with the exit codes of cli.md: 0 for --help, 2 for bad usage.
#include <optional>

#include <CLI/CLI.hpp>

namespace slant {

// Parses; returns the exit code to leave with, or nullopt to go on.
inline std::optional<int> parse_command_line(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return std::nullopt;
}

}  // namespace slant
