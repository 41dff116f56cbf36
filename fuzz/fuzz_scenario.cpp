// libFuzzer: the scenario loader (specs/scenario.md) on arbitrary text. A bad
// file is a ScenarioError with a message that names the file; anything else
// thrown, or a crash, is a bug. A scenario it accepts must pass validation.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "slant/sim/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const slant::sim::Scenario s = slant::sim::parse_scenario(text, "fuzz.toml");
    slant::sim::validate_scenario(s);
  } catch (const slant::sim::ScenarioError& e) {
    if (std::string(e.what()).find("fuzz.toml") == std::string::npos) std::abort();
  }
  return 0;
}
