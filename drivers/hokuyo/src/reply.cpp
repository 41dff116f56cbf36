#include "slant/hokuyo/reply.hpp"

#include "slant/scan.hpp"

namespace slant::hokuyo {

std::string_view command_name(ScipCommand command) {
  switch (command) {
    case ScipCommand::kMD: return "MD";
    case ScipCommand::kME: return "ME";
    case ScipCommand::kMS: return "MS";
    case ScipCommand::kGD: return "GD";
    case ScipCommand::kGS: return "GS";
    case ScipCommand::kVV: return "VV";
    case ScipCommand::kPP: return "PP";
    case ScipCommand::kII: return "II";
    case ScipCommand::kBM: return "BM";
    case ScipCommand::kQT: return "QT";
    case ScipCommand::kRS: return "RS";
    case ScipCommand::kRT: return "RT";
    case ScipCommand::kRB: return "RB";
    case ScipCommand::kTM: return "TM";
    case ScipCommand::kScip20: return "SCIP2.0";
    case ScipCommand::kUnknown: break;
  }
  return "unknown";
}

std::string_view reason_name(ScipErrorReason reason) {
  switch (reason) {
    case ScipErrorReason::kJunkSkipped: return "junk skipped";
    case ScipErrorReason::kLineTooLong: return "line too long";
    case ScipErrorReason::kBadEcho: return "bad echo";
    case ScipErrorReason::kBadStatus: return "bad status line";
    case ScipErrorReason::kBadSum: return "bad sum";
    case ScipErrorReason::kBadChar: return "bad data char";
    case ScipErrorReason::kBadLength: return "wrong data length";
    case ScipErrorReason::kTruncated: return "reply truncated";
    case ScipErrorReason::kReplyTooLong: return "reply too long";
    case ScipErrorReason::kInfoSum: return "info line sum wrong";
  }
  return "unknown";
}

namespace {

constexpr std::size_t kMaxTagLength = 16;
constexpr std::size_t kMaxCommandLineLength = 40;

bool is_capital(char c) { return c >= 'A' && c <= 'Z'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_printable(char c) { return c >= 0x20 && c <= 0x7E; }

// Parses n decimal digits at s; false if any is not a digit.
bool read_digits(std::string_view s, std::size_t pos, std::size_t n, int& value) {
  int v = 0;
  for (std::size_t i = pos; i < pos + n; ++i) {
    if (!is_digit(s[i])) return false;
    v = v * 10 + (s[i] - '0');
  }
  value = v;
  return true;
}

struct NamedCommand {
  std::string_view name;
  ScipCommand command;
};
constexpr NamedCommand kCommands[] = {
    {"MD", ScipCommand::kMD}, {"ME", ScipCommand::kME}, {"MS", ScipCommand::kMS},
    {"GD", ScipCommand::kGD}, {"GS", ScipCommand::kGS}, {"VV", ScipCommand::kVV},
    {"PP", ScipCommand::kPP}, {"II", ScipCommand::kII}, {"BM", ScipCommand::kBM},
    {"QT", ScipCommand::kQT}, {"RS", ScipCommand::kRS}, {"RT", ScipCommand::kRT},
    {"RB", ScipCommand::kRB}, {"TM", ScipCommand::kTM},
};

bool parse_scan_params(std::string_view body, bool streaming, ScipReplyInfo& info) {
  const std::size_t want = streaming ? 15 : 12;
  if (body.size() != want) return false;
  int first = 0, last = 0, cluster = 0;
  if (!read_digits(body, 2, 4, first) || !read_digits(body, 6, 4, last) ||
      !read_digits(body, 10, 2, cluster)) {
    return false;
  }
  int interval = -1, remaining = -1;
  if (streaming && (!read_digits(body, 12, 1, interval) || !read_digits(body, 13, 2, remaining))) {
    return false;
  }
  if (cluster == 0) cluster = 1;
  if (first > last || scan_value_count(first, last, cluster) > kMaxSteps) return false;
  info.first_step = first;
  info.last_step = last;
  info.cluster = cluster;
  info.scan_interval = interval;
  info.remaining_scans = remaining;
  return true;
}

}  // namespace

CommandMatch parse_command_line(std::string_view line, ScipReplyInfo& info) {
  info.command = ScipCommand::kUnknown;
  info.echo = line;
  info.tag = {};
  info.params_valid = false;
  info.first_step = info.last_step = info.scan_interval = info.remaining_scans = -1;
  info.cluster = 1;
  info.tm_code = -1;
  if (line.size() < 2 || line.size() > kMaxCommandLineLength) return CommandMatch::kNone;
  if (!is_capital(line[0]) || !is_capital(line[1])) return CommandMatch::kNone;
  for (char c : line) {
    if (!is_printable(c)) return CommandMatch::kNone;
  }
  std::string_view body = line;
  const std::size_t semi = line.find(';');
  bool tag_ok = true;
  if (semi != std::string_view::npos) {
    body = line.substr(0, semi);
    info.tag = line.substr(semi + 1);
    tag_ok = !info.tag.empty() && info.tag.size() <= kMaxTagLength;
  }
  if (body == "SCIP2.0") {
    info.command = ScipCommand::kScip20;
    info.params_valid = true;
  } else {
    for (const NamedCommand& c : kCommands) {
      if (body.substr(0, 2) == c.name) info.command = c.command;
    }
    switch (info.command) {
      case ScipCommand::kMD:
      case ScipCommand::kME:
      case ScipCommand::kMS:
        info.params_valid = parse_scan_params(body, true, info);
        break;
      case ScipCommand::kGD:
      case ScipCommand::kGS:
        info.params_valid = parse_scan_params(body, false, info);
        break;
      case ScipCommand::kTM:
        if (body.size() == 3 && body[2] >= '0' && body[2] <= '2') {
          info.tm_code = body[2] - '0';
          info.params_valid = true;
        }
        break;
      case ScipCommand::kUnknown:
        break;
      default:
        info.params_valid = body.size() == 2;
        break;
    }
  }
  if (info.command != ScipCommand::kUnknown && info.params_valid && tag_ok) {
    return CommandMatch::kStrict;
  }
  return CommandMatch::kLenient;
}

}  // namespace slant::hokuyo
