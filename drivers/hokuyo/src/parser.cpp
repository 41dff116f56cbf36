#include "slant/hokuyo/parser.hpp"

#include <algorithm>
#include <cstring>

#include "slant/hokuyo/encoding.hpp"

namespace slant::hokuyo {

namespace {

bool is_status_char(char c) { return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'Z'); }

bool is_valid_status_line(std::string_view line) {
  return line.size() == 3 && is_status_char(line[0]) && is_status_char(line[1]) &&
         line[2] == sum_char(line.substr(0, 2));
}

// Info lines are "KEY:VALUE;S" with a 4-capital key (VEND, MODL, DMIN, ...).
// The 4-letter rule keeps a TM1 time line ("xxxx" + sum) from looking like one.
bool is_info_line(std::string_view line) {
  if (line.size() < 7 || line[line.size() - 2] != ';' || line[4] != ':') return false;
  for (std::size_t i = 0; i < 4; ++i) {
    if (line[i] < 'A' || line[i] > 'Z') return false;
  }
  return true;
}

bool is_strict_echo(std::string_view line) {
  ScipReplyInfo scratch;
  return parse_command_line(line, scratch) == CommandMatch::kStrict;
}

bool is_strict_scan_echo(std::string_view line) {
  ScipReplyInfo scratch;
  return parse_command_line(line, scratch) == CommandMatch::kStrict &&
         is_scan_command(scratch.command);
}

}  // namespace

ScipParser::ScipParser(ScipListener& listener) : listener_(listener) {}

void ScipParser::feed(const char* data, std::size_t n) {
  counters_.bytes_total += n;
  std::size_t i = 0;
  while (i < n) {
    if (state_ == State::kScanData && line_len_ == 0) {
      // A whole data line in the input: checked (and copied) straight from it,
      // as on_scan_data would; anything else takes the general path below.
      const std::size_t block = std::min(kScanBlockChars, expected_chars_ - received_chars_);
      if (n - i >= block + 2 && data[i + block + 1] == '\n' &&
          check_data_line(data + i, block, data[i + block], data_buf_ + received_chars_) == LineVerdict::kOk) {
        accept_data_line(block);
        offset_ += block + 2;
        i += block + 2;
        line_start_ = offset_;
        continue;
      }
    }
    const void* lf = std::memchr(data + i, '\n', n - i);
    const std::size_t end = lf ? static_cast<std::size_t>(static_cast<const char*>(lf) - data) : n;
    // Copy the bytes before the LF into the line buffer, handling overflow.
    while (i < end) {
      if (line_len_ == kMaxLineLength) handle_overflow();
      const std::size_t room = kMaxLineLength - line_len_;
      const std::size_t take = std::min(room, end - i);
      std::memcpy(line_buf_ + line_len_, data + i, take);
      line_len_ += take;
      offset_ += take;
      i += take;
    }
    if (lf) {
      ++offset_;
      ++i;
      const std::uint64_t start = line_start_;
      const std::size_t len = line_len_;
      line_len_ = 0;
      line_start_ = offset_;
      handle_line(std::string_view(line_buf_, len), start);
    }
  }
}

void ScipParser::reset() {
  if (state_ == State::kLost) {
    skip_junk(line_start_, line_len_);
    end_junk_run();
  } else if (state_ != State::kIdle) {
    counters_.bytes_skipped += reply_bytes_ + line_len_;
  } else {
    counters_.bytes_skipped += line_len_;
  }
  line_start_ += line_len_;
  line_len_ = 0;
  candidate_from_lost_ = false;
  after_discard_ = false;
  state_ = State::kIdle;
}

void ScipParser::report(ScipErrorReason reason, std::uint64_t off, std::uint64_t length,
                        bool rejected) {
  ScipError e;
  e.reason = reason;
  e.offset = off;
  e.length = length;
  e.command = state_ == State::kIdle || state_ == State::kLost ? ScipCommand::kUnknown
                                                               : info_.command;
  e.line_index = data_line_index_;
  e.rejected = rejected;
  listener_.on_error(e);
}

void ScipParser::skip_junk(std::uint64_t off, std::uint64_t n) {
  if (junk_len_ == 0) junk_start_ = off;
  state_ = State::kLost;
  junk_len_ += n;
  counters_.bytes_skipped += n;
}

// The unconfirmed echo was not followed by a valid status: it was junk too.
void ScipParser::abandon_candidate() {
  candidate_from_lost_ = false;
  if (candidate_after_discard_) {
    // Still inside the wreck of a rejected reply.
    counters_.bytes_skipped += reply_bytes_;
    state_ = State::kIdle;
    after_discard_ = true;
  } else {
    skip_junk(info_.offset, reply_bytes_);
  }
  reply_bytes_ = 0;
}

void ScipParser::count_rejection(ScipErrorReason reason, bool scan) {
  if (scan) {
    ++counters_.scans_rejected;
    ++counters_.scans_rejected_by_reason[static_cast<std::size_t>(reason)];
  } else {
    ++counters_.replies_rejected;
  }
}

void ScipParser::end_junk_run() {
  if (junk_len_ == 0) return;
  ScipError e;
  e.reason = ScipErrorReason::kJunkSkipped;
  e.offset = junk_start_;
  e.length = junk_len_;
  e.rejected = false;
  listener_.on_error(e);
  junk_len_ = 0;
}

// A line longer than any reply line. Inside a reply that is damage; between
// replies it is junk, of which only the tail is kept (an echo may end it).
void ScipParser::handle_overflow() {
  switch (state_) {
    case State::kIdle:
    case State::kLost:
      break;
    case State::kDiscardReply:
      state_ = State::kIdle;  // already rejected; the long line is junk
      break;
    case State::kStatus:
      if (candidate_from_lost_) {
        abandon_candidate();
        break;
      }
      [[fallthrough]];
    default: {
      report(ScipErrorReason::kLineTooLong, line_start_, line_len_, true);
      count_rejection(ScipErrorReason::kLineTooLong,
                      is_scan_command(info_.command) && state_ != State::kReplyLines);
      counters_.bytes_skipped += reply_bytes_;
      reply_bytes_ = 0;
      state_ = State::kIdle;
      break;
    }
  }
  // Keep the last kMaxEchoLength bytes; the rest is junk.
  const std::size_t drop = line_len_ - kMaxEchoLength;
  skip_junk(line_start_, drop);
  std::memmove(line_buf_, line_buf_ + drop, kMaxEchoLength);
  line_len_ = kMaxEchoLength;
  line_start_ += drop;
}

void ScipParser::handle_line(std::string_view line, std::uint64_t off) {
  switch (state_) {
    case State::kIdle:
    case State::kLost:
      examine_between(line, off);
      return;
    case State::kStatus:
      on_status(line, off);
      return;
    case State::kTimestamp:
      on_timestamp(line, off);
      return;
    case State::kScanData:
      on_scan_data(line, off);
      return;
    case State::kScanEnd:
      on_scan_end(line, off);
      return;
    case State::kReplyLines:
      on_reply_line(line, off);
      return;
    case State::kDiscardReply:
      examine_discarded(line, off);
      return;
  }
}

// Between replies: an echo starts the next reply; anything else is junk. A junk
// line may end in the echo of a scan (a lost LF, or noise before the echo).
void ScipParser::examine_between(std::string_view line, std::uint64_t off) {
  ScipReplyInfo scratch;
  const CommandMatch match = parse_command_line(line, scratch);
  if (match == CommandMatch::kStrict) {
    begin_reply(line, off, state_ == State::kLost);
    return;
  }
  if (begin_reply_at_echo_tail(line, off, true)) return;
  if (match == CommandMatch::kLenient) {
    // Maybe a command the sensor refuses: trusted only once its status is read.
    begin_reply(line, off, true);
    return;
  }
  if (after_discard_) {
    // Still the wreck of the reply just rejected (e.g. a spurious empty line
    // inside it): part of that rejection, not a new loss of sync.
    counters_.bytes_skipped += line.size() + 1;
    state_ = State::kDiscardReply;
    return;
  }
  skip_junk(off, line.size() + 1);
}

// A line that ends in the echo of a scan (an LF lost before it, or noise).
bool ScipParser::begin_reply_at_echo_tail(std::string_view line, std::uint64_t off,
                                          bool between) {
  constexpr std::size_t kShortestScanEcho = 12;
  for (std::size_t i = 1; i + kShortestScanEcho <= line.size(); ++i) {
    if (line[i] == 'M' || line[i] == 'G') {
      const std::string_view tail = line.substr(i);
      if (is_strict_scan_echo(tail)) {
        if (between && !after_discard_) {
          skip_junk(off, i);
          begin_reply(tail, off + i, true);
        } else {
          counters_.bytes_skipped += i;  // the end of a rejected reply
          begin_reply(tail, off + i, false);
        }
        return true;
      }
    }
  }
  return false;
}

// Rest of a rejected reply: its empty line ends it; a strict echo starts the next.
void ScipParser::examine_discarded(std::string_view line, std::uint64_t off) {
  if (line.empty()) {
    counters_.bytes_skipped += 1;
    state_ = State::kIdle;
    after_discard_ = true;
    return;
  }
  if (is_strict_echo(line)) {
    begin_reply(line, off, false);
    return;
  }
  if (begin_reply_at_echo_tail(line, off, false)) return;
  counters_.bytes_skipped += line.size() + 1;
  state_ = State::kDiscardReply;
}

void ScipParser::begin_reply(std::string_view echo, std::uint64_t off, bool from_lost) {
  const std::size_t n = std::min(echo.size(), kMaxEchoLength);
  std::memcpy(echo_buf_, echo.data(), n);
  parse_command_line(std::string_view(echo_buf_, n), info_);
  info_.offset = off;
  info_.status = {};
  reply_bytes_ = echo.size() + 1;
  candidate_from_lost_ = from_lost;
  candidate_after_discard_ = from_lost && after_discard_;
  after_discard_ = false;
  data_line_index_ = -1;
  state_ = State::kStatus;
}

void ScipParser::reject(ScipErrorReason reason, std::string_view line, std::uint64_t off,
                        bool scan) {
  if (reason != ScipErrorReason::kBadStatus && is_strict_echo(line)) {
    reason = ScipErrorReason::kTruncated;
  }
  report(reason, off, line.size(), true);
  count_rejection(reason, scan);
  counters_.bytes_skipped += reply_bytes_;
  reply_bytes_ = 0;
  examine_discarded(line, off);
}

void ScipParser::on_status(std::string_view line, std::uint64_t off) {
  if (!is_valid_status_line(line)) {
    if (candidate_from_lost_) {
      abandon_candidate();
      examine_between(line, off);
      return;
    }
    reject(ScipErrorReason::kBadStatus, line, off, is_scan_command(info_.command));
    return;
  }
  if (candidate_from_lost_) {
    candidate_from_lost_ = false;
    if (junk_len_ > 0) {
      ++counters_.resyncs;
      end_junk_run();
    }
  }
  status_buf_[0] = line[0];
  status_buf_[1] = line[1];
  info_.status = std::string_view(status_buf_, 2);
  data_line_index_ = 0;

  const ScipCommand c = info_.command;
  const bool streaming = is_streaming_command(c);
  if (info_.status_is("99") && !streaming) {
    // 99 is only ever a streamed scan: a scan whose echo is damaged.
    reject(ScipErrorReason::kBadEcho, line, off, true);
    return;
  }
  reply_bytes_ += line.size() + 1;
  const bool scan_follows = (streaming && info_.status_is("99")) ||
                            (is_scan_command(c) && !streaming && info_.status_is("00"));
  if (scan_follows) {
    if (!info_.params_valid) {
      // An intact status for a scan whose parameters cannot be read.
      report(ScipErrorReason::kBadEcho, info_.offset, info_.echo.size(), true);
      count_rejection(ScipErrorReason::kBadEcho, true);
      counters_.bytes_skipped += reply_bytes_;
      reply_bytes_ = 0;
      state_ = State::kDiscardReply;
      return;
    }
    chars_per_value_ = (c == ScipCommand::kMS || c == ScipCommand::kGS) ? 2 : 3;
    const int count = scan_value_count(info_.first_step, info_.last_step, info_.cluster);
    const std::size_t per_step =
        static_cast<std::size_t>(chars_per_value_) * (c == ScipCommand::kME ? 2u : 1u);
    expected_chars_ = static_cast<std::size_t>(count) * per_step;
    received_chars_ = 0;
    state_ = State::kTimestamp;
    return;
  }
  text_len_ = 0;
  lines_.clear();
  state_ = State::kReplyLines;
}

void ScipParser::on_timestamp(std::string_view line, std::uint64_t off) {
  if (line.size() != 5) {
    reject(ScipErrorReason::kBadLength, line, off, true);
    return;
  }
  if (line[4] != sum_char(line.substr(0, 4))) {
    reject(ScipErrorReason::kBadSum, line, off, true);
    return;
  }
  std::uint32_t t = 0;
  if (!decode_chars(line.data(), 4, t)) {
    reject(ScipErrorReason::kBadChar, line, off, true);
    return;
  }
  scan_.sensor_time_ms = t;
  reply_bytes_ += line.size() + 1;
  data_line_index_ = 1;
  state_ = State::kScanData;
}

void ScipParser::on_scan_data(std::string_view line, std::uint64_t off) {
  const std::size_t block = std::min(kScanBlockChars, expected_chars_ - received_chars_);
  if (line.size() != block + 1) {
    reject(ScipErrorReason::kBadLength, line, off, true);
    return;
  }
  switch (check_data_line(line.data(), block, line[block], data_buf_ + received_chars_)) {
    case LineVerdict::kBadSum:
      reject(ScipErrorReason::kBadSum, line, off, true);
      return;
    case LineVerdict::kBadChar:
      reject(ScipErrorReason::kBadChar, line, off, true);
      return;
    case LineVerdict::kOk:
      break;
  }
  accept_data_line(block);
}

// A data line of `block` chars passed its checks (its chars are in data_buf_).
void ScipParser::accept_data_line(std::size_t block) {
  received_chars_ += block;
  reply_bytes_ += block + 2;  // payload, sum char, LF
  ++data_line_index_;
  if (received_chars_ == expected_chars_) state_ = State::kScanEnd;
}

void ScipParser::on_scan_end(std::string_view line, std::uint64_t off) {
  if (!line.empty()) {
    // More data than the echoed step range asks for.
    reject(ScipErrorReason::kBadLength, line, off, true);
    return;
  }
  reply_bytes_ += 1;
  deliver_scan();
}

void ScipParser::deliver_scan() {
  const ScipCommand c = info_.command;
  const int count = scan_value_count(info_.first_step, info_.last_step, info_.cluster);
  scan_.first_step = info_.first_step;
  scan_.last_step = info_.last_step;
  scan_.cluster = info_.cluster;
  scan_.count = count;
  scan_.t_step0_ns = 0;
  scan_.has_intensity = c == ScipCommand::kME;
  const int cpv = chars_per_value_;
  // The chars were checked line by line. Past the values the arrays are 0;
  // only what the scan before wrote there needs clearing.
  const int stride = scan_.has_intensity ? 2 * cpv : cpv;
  decode_values(data_buf_, count, cpv, stride, scan_.range_mm.data());
  if (range_zero_from_ > count) {
    std::fill(scan_.range_mm.begin() + count, scan_.range_mm.begin() + range_zero_from_, 0u);
  }
  range_zero_from_ = count;
  const int intensities = scan_.has_intensity ? count : 0;
  if (scan_.has_intensity) decode_values(data_buf_ + cpv, count, cpv, stride, scan_.intensity.data());
  if (intensity_zero_from_ > intensities) {
    std::fill(scan_.intensity.begin() + intensities, scan_.intensity.begin() + intensity_zero_from_, 0u);
  }
  intensity_zero_from_ = intensities;
  ++counters_.scans_ok;
  counters_.bytes_delivered += reply_bytes_;
  reply_bytes_ = 0;
  state_ = State::kIdle;
  listener_.on_scan(scan_, info_);
}

void ScipParser::on_reply_line(std::string_view line, std::uint64_t off) {
  if (line.empty()) {
    reply_bytes_ += 1;
    deliver_reply();
    return;
  }
  const bool info = is_info_line(line);
  const std::size_t payload_len = line.size() - (info ? 2 : 1);
  const std::string_view payload = line.substr(0, payload_len);
  const bool sum_ok = line.back() == sum_char(payload);
  if (!info && !sum_ok) {
    // A strict echo here means the reply lost its end (reject() checks that).
    reject(ScipErrorReason::kBadSum, line, off, false);
    return;
  }
  if (lines_.size() == kMaxReplyLines) {
    reject(ScipErrorReason::kReplyTooLong, line, off, false);
    return;
  }
  if (!sum_ok) {
    ++counters_.info_sum_warnings;
    report(ScipErrorReason::kInfoSum, off, line.size(), false);
  }
  char* dst = text_buf_ + text_len_;
  std::memcpy(dst, payload.data(), payload_len);
  text_len_ += payload_len;
  ScipLine l;
  l.payload = std::string_view(dst, payload_len);
  l.is_info = info;
  l.sum_ok = sum_ok;
  if (info) {
    l.key = l.payload.substr(0, 4);
    l.value = l.payload.substr(5);
  }
  lines_.push(l);
  reply_bytes_ += line.size() + 1;
  ++data_line_index_;
}

void ScipParser::deliver_reply() {
  if (info_.ok()) {
    ++counters_.replies_ok;
  } else {
    ++counters_.error_replies;
  }
  counters_.bytes_delivered += reply_bytes_;
  reply_bytes_ = 0;
  state_ = State::kIdle;
  listener_.on_reply(info_, lines_);
}

}  // namespace slant::hokuyo
