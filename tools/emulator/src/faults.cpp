#include "slant/emulator/faults.hpp"

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

namespace slant::emulator {

namespace {

double number(const std::string& text, const std::string& item) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || !(v >= 0.0)) {
    throw std::invalid_argument("--faults: '" + item + "': '" + text +
                                "' is not a non-negative number");
  }
  return v;
}

}  // namespace

FaultPlan parse_faults(const std::string& spec) {
  FaultPlan plan;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    if (item == "tm-mode") {
      plan.start_in_time_mode = true;
      continue;
    }
    const std::size_t eq = item.find('=');
    if (eq != std::string::npos) {
      const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
      if (key == "corrupt") {
        plan.corrupt_rate = number(value, item);
        if (plan.corrupt_rate > 1.0) {
          throw std::invalid_argument("--faults: '" + item + "': a rate is at most 1");
        }
      } else if (key == "seed") {
        plan.seed = static_cast<std::uint64_t>(number(value, item));
      } else {
        throw std::invalid_argument("--faults: '" + item + "': unknown setting '" + key + "'");
      }
      continue;
    }
    const std::size_t at = item.find('@');
    if (at == std::string::npos) {
      throw std::invalid_argument("--faults: '" + item +
                                  "': expected unplug@T[:D], stall@T, hang@T[:D], "
                                  "status@T[:CC], reboot@T[:D], burst@T[:D], reset@T, "
                                  "corrupt=RATE, seed=N or tm-mode");
    }
    const std::string name = item.substr(0, at);
    std::string when = item.substr(at + 1), extra;
    const std::size_t colon = when.find(':');
    if (colon != std::string::npos) {
      extra = when.substr(colon + 1);
      when = when.substr(0, colon);
    }
    FaultEvent e;
    e.at_s = number(when, item);
    if (name == "unplug") {
      e.kind = FaultEvent::Kind::kUnplug;
      e.duration_s = extra.empty() ? 1.0 : number(extra, item);
    } else if (name == "hang") {
      e.kind = FaultEvent::Kind::kHang;
      e.duration_s = extra.empty() ? 2.0 : number(extra, item);
    } else if (name == "reboot") {
      e.kind = FaultEvent::Kind::kReboot;
      e.duration_s = extra.empty() ? 1.0 : number(extra, item);
    } else if (name == "burst") {
      e.kind = FaultEvent::Kind::kBurst;
      e.duration_s = extra.empty() ? 0.1 : number(extra, item);
    } else if (name == "reset") {
      e.kind = FaultEvent::Kind::kReset;
      if (!extra.empty()) {
        throw std::invalid_argument("--faults: '" + item + "': reset takes no duration");
      }
    } else if (name == "stall") {
      e.kind = FaultEvent::Kind::kStall;
      if (!extra.empty()) throw std::invalid_argument("--faults: '" + item + "': stall takes no duration");
    } else if (name == "status") {
      e.kind = FaultEvent::Kind::kStatus;
      e.status = extra.empty() ? "21" : extra;
      if (e.status.size() != 2) {
        throw std::invalid_argument("--faults: '" + item + "': a status is two characters");
      }
    } else {
      throw std::invalid_argument("--faults: '" + item + "': unknown fault '" + name + "'");
    }
    plan.events.push_back(e);
  }
  std::stable_sort(plan.events.begin(), plan.events.end(),
                   [](const FaultEvent& a, const FaultEvent& b) { return a.at_s < b.at_s; });
  return plan;
}

}  // namespace slant::emulator
