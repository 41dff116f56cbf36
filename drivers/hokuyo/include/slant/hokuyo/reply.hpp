#pragma once
// What the SCIP parser reports: reply headers, reply lines, errors, counters.
// Views point into the parser's fixed buffers and are valid only during the
// listener callback that receives them.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace slant::hokuyo {

enum class ScipCommand : std::uint8_t {
  kUnknown,  // two capital letters the parser does not know (reported, not interpreted)
  kMD,
  kME,
  kMS,
  kGD,
  kGS,
  kVV,
  kPP,
  kII,
  kBM,
  kQT,
  kRS,
  kRT,
  kRB,
  kTM,
  kScip20,  // "SCIP2.0"
};

std::string_view command_name(ScipCommand command);
// MD, ME, MS, GD, GS: replies that carry a timestamp and range data.
constexpr bool is_scan_command(ScipCommand c) {
  return c == ScipCommand::kMD || c == ScipCommand::kME || c == ScipCommand::kMS ||
         c == ScipCommand::kGD || c == ScipCommand::kGS;
}
// MD, ME, MS: acknowledged with 00, then each scan with status 99.
constexpr bool is_streaming_command(ScipCommand c) {
  return c == ScipCommand::kMD || c == ScipCommand::kME || c == ScipCommand::kMS;
}

// Header of one reply: the echoed command line and the status.
struct ScipReplyInfo {
  ScipCommand command = ScipCommand::kUnknown;
  std::string_view echo;    // whole echo line, tag included
  std::string_view tag;     // text after ';' in the echo, empty if none
  std::string_view status;  // two chars: "00", "99", "04", "0E", ...
  std::uint64_t offset = 0;  // stream offset of the first byte of the echo
  bool params_valid = false;  // the echo's parameters have the command's shape
  // Scan commands (MD/ME/MS/GD/GS) with params_valid:
  int first_step = -1;
  int last_step = -1;
  int cluster = 1;          // cc, 0 read as 1
  int scan_interval = -1;   // MD/ME/MS skip field i
  int remaining_scans = -1; // MD/ME/MS nn: counts down for a finite request, 00 forever
  // TM: 0, 1 or 2; -1 otherwise.
  int tm_code = -1;

  bool status_is(std::string_view s) const { return status == s; }
  // Status 00 or 99; anything else is an error reply whose code is `status`.
  bool ok() const { return status == "00" || status == "99"; }
};

// One data line of a non-scan reply, its sum char removed.
struct ScipLine {
  std::string_view payload;  // "KEY:VALUE" for info lines, the raw data otherwise
  std::string_view key;      // info lines only
  std::string_view value;    // info lines only
  bool is_info = false;      // "KEY:VALUE;S" with a 4-letter capital key
  bool sum_ok = true;        // info lines may carry a wrong sum (accepted, counted)
};

inline constexpr int kMaxReplyLines = 16;

class ScipReplyLines {
 public:
  int size() const { return count_; }
  bool empty() const { return count_ == 0; }
  const ScipLine& operator[](int i) const { return lines_[static_cast<std::size_t>(i)]; }
  const ScipLine* begin() const { return lines_.data(); }
  const ScipLine* end() const { return lines_.data() + count_; }
  // Value of info line KEY, or nullptr-like empty view with found=false.
  bool find(std::string_view key, std::string_view& value) const {
    for (int i = 0; i < count_; ++i) {
      const ScipLine& l = lines_[static_cast<std::size_t>(i)];
      if (l.is_info && l.key == key) {
        value = l.value;
        return true;
      }
    }
    return false;
  }

  // For the parser (and tests that build replies by hand).
  void clear() { count_ = 0; }
  bool push(const ScipLine& line) {
    if (count_ == kMaxReplyLines) return false;
    lines_[static_cast<std::size_t>(count_++)] = line;
    return true;
  }

 private:
  std::array<ScipLine, kMaxReplyLines> lines_{};
  int count_ = 0;
};

enum class ScipErrorReason : std::uint8_t {
  kJunkSkipped,   // bytes outside any reply skipped before the next echo (length = bytes)
  kLineTooLong,   // no LF within the longest line a reply may have
  kBadEcho,       // echo of a scan with malformed or impossible parameters
  kBadStatus,     // status line malformed, wrong sum, or not possible for the command
  kBadSum,        // a data line (scan data, timestamp, TM1 time) with a wrong sum
  kBadChar,       // a scan data char outside the 6-bit encoding range
  kBadLength,     // data length does not match the echoed step range / block size
  kTruncated,     // a new echo arrived before the reply was complete
  kReplyTooLong,  // more lines than a non-scan reply can have
  kInfoSum,       // warning only: an info line with a wrong sum, reply kept
};
inline constexpr int kScipErrorReasonCount = 10;
std::string_view reason_name(ScipErrorReason reason);

struct ScipError {
  ScipErrorReason reason = ScipErrorReason::kJunkSkipped;
  std::uint64_t offset = 0;   // stream offset of the offending line (or junk run start)
  std::uint64_t length = 0;   // bytes skipped (kJunkSkipped), else the line's length
  ScipCommand command = ScipCommand::kUnknown;  // of the reply concerned, if any
  int line_index = -1;        // data line within the reply (0 = first after status)
  bool rejected = true;       // false for warnings (kInfoSum, kJunkSkipped)
};

struct ScipCounters {
  std::uint64_t bytes_total = 0;
  std::uint64_t bytes_delivered = 0;  // bytes of replies handed to the listener
  std::uint64_t bytes_skipped = 0;    // junk + rejected replies
  std::uint64_t resyncs = 0;          // junk runs that ended on an echo
  std::uint64_t scans_ok = 0;
  std::uint64_t scans_rejected = 0;
  std::array<std::uint64_t, kScipErrorReasonCount> scans_rejected_by_reason{};
  std::uint64_t replies_ok = 0;       // non-scan replies with status 00/99
  std::uint64_t error_replies = 0;    // replies with any other status
  std::uint64_t replies_rejected = 0; // non-scan replies dropped as damaged
  std::uint64_t info_sum_warnings = 0;

  std::uint64_t rejected(ScipErrorReason r) const {
    return scans_rejected_by_reason[static_cast<std::size_t>(r)];
  }
};

}  // namespace slant::hokuyo

namespace slant::hokuyo {

// How well a line matches the shape of a SCIP command line (as the host sends it
// and the sensor echoes it).
enum class CommandMatch : std::uint8_t {
  kNone,     // not a command line
  kLenient,  // two capitals + printable text: maybe a command the sensor will refuse
  kStrict,   // a known command with parameters of its exact shape
};

// Classifies `line` (no LF) and fills command, echo, tag, params_valid and the
// parameter fields of `info` (status and offset are left alone). Scan parameters
// are valid only if first <= last and the scan fits slant::kMaxSteps values.
CommandMatch parse_command_line(std::string_view line, ScipReplyInfo& info);

// Number of values a scan request asks for: ceil((last - first + 1) / cluster).
constexpr int scan_value_count(int first_step, int last_step, int cluster) {
  return (last_step - first_step) / (cluster < 1 ? 1 : cluster) + 1;
}

}  // namespace slant::hokuyo
