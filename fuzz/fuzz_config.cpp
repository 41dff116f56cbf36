// libFuzzer: the configuration file loader on arbitrary text. A bad file is a
// ConfigError naming the file; anything else thrown, or a crash, is a bug. A
// configuration it accepts must print (to_toml) to a text it reads back.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "slant/config_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  slant::Config config;
  try {
    slant::apply_config(text, "fuzz.toml", config);
  } catch (const slant::ConfigError& e) {
    if (std::string(e.what()).find("fuzz.toml") == std::string::npos) std::abort();
    return 0;
  }
  const std::string printed = slant::to_toml(config);
  slant::Config again;
  try {
    slant::apply_config(printed, "printed.toml", again);
  } catch (const slant::ConfigError&) {
    std::abort();  // what it printed, it must read back
  }
  if (slant::to_toml(again) != printed) std::abort();
  return 0;
}
