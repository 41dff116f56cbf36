#include "slant/emulator/faults.hpp"

#include <algorithm>
#include <array>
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

// What follows a fault's ':' in NAME@T[:X].
enum class Extra { kNone, kDuration, kStatus };

struct FaultKind {
  const char* name;
  FaultEvent::Kind kind;
  Extra extra;
  double default_duration_s;
};

constexpr std::array<FaultKind, 7> kFaults = {{
    {"unplug", FaultEvent::Kind::kUnplug, Extra::kDuration, 1.0},
    {"hang", FaultEvent::Kind::kHang, Extra::kDuration, 2.0},
    {"reboot", FaultEvent::Kind::kReboot, Extra::kDuration, 1.0},
    {"burst", FaultEvent::Kind::kBurst, Extra::kDuration, 0.1},
    {"reset", FaultEvent::Kind::kReset, Extra::kNone, 0.0},
    {"stall", FaultEvent::Kind::kStall, Extra::kNone, 0.0},
    {"status", FaultEvent::Kind::kStatus, Extra::kStatus, 0.0},
}};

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
    const auto fault = std::find_if(kFaults.begin(), kFaults.end(), [&](const FaultKind& f) { return name == f.name; });
    if (fault == kFaults.end())
      throw std::invalid_argument("--faults: '" + item + "': unknown fault '" + name + "'");
    FaultEvent e;
    e.kind = fault->kind;
    e.at_s = number(when, item);
    switch (fault->extra) {
      case Extra::kNone:
        if (!extra.empty())
          throw std::invalid_argument("--faults: '" + item + "': " + name + " takes no duration");
        break;
      case Extra::kDuration:
        e.duration_s = extra.empty() ? fault->default_duration_s : number(extra, item);
        break;
      case Extra::kStatus:
        e.status = extra.empty() ? "21" : extra;
        if (e.status.size() != 2)
          throw std::invalid_argument("--faults: '" + item + "': a status is two characters");
        break;
    }
    plan.events.push_back(e);
  }
  std::stable_sort(plan.events.begin(), plan.events.end(),
                   [](const FaultEvent& a, const FaultEvent& b) { return a.at_s < b.at_s; });
  return plan;
}

}  // namespace slant::emulator
