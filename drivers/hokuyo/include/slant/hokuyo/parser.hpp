#pragma once
// The one incremental SCIP 2.0 stream parser (driver and replay both use it).
// Bytes in, in any split; complete replies out through a listener. Fixed buffers,
// no allocation, no exceptions. A damaged scan is rejected whole and counted; the
// parser resynchronises on the next plausible echo line.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "slant/hokuyo/reply.hpp"
#include "slant/hokuyo/scan_decode.hpp"
#include "slant/scan.hpp"

namespace slant::hokuyo {

class ScipListener {
 public:
  virtual ~ScipListener() = default;
  // A complete, intact scan (MD/ME/MS with status 99, GD/GS with 00).
  // scan.t_step0_ns is left 0: placing the scan in host time is the caller's job.
  virtual void on_scan(const Scan& scan, const ScipReplyInfo& info) = 0;
  // Any other complete reply, error statuses included (info.ok() == false).
  virtual void on_reply(const ScipReplyInfo& info, const ScipReplyLines& lines) = 0;
  // A rejected reply, skipped junk, or a warning (error.rejected == false).
  virtual void on_error(const ScipError& error) = 0;
};

// Longest line a reply may have (payload + sum); echoes are much shorter.
inline constexpr std::size_t kMaxLineLength = 160;
// Longest echo line: "MD0000108001000" + ';' + 16-char tag, with room to spare.
inline constexpr std::size_t kMaxEchoLength = 40;
// Scan data of the largest reply: ME, 1081 steps x (3 + 3) chars.
inline constexpr std::size_t kMaxScanChars = static_cast<std::size_t>(kMaxSteps) * 6;
inline constexpr std::size_t kScanBlockChars = 64;

class ScipParser {
 public:
  explicit ScipParser(ScipListener& listener);
  ScipParser(const ScipParser&) = delete;
  ScipParser& operator=(const ScipParser&) = delete;

  void feed(const char* data, std::size_t n);
  void feed(std::string_view bytes) { feed(bytes.data(), bytes.size()); }

  // Forget a partial line or reply (e.g. after the link was reopened); its bytes
  // count as skipped. Counters and the stream offset carry on.
  void reset();

  const ScipCounters& counters() const { return counters_; }
  std::uint64_t offset() const { return offset_; }
  // True between replies (no partial reply buffered).
  bool idle() const { return state_ == State::kIdle && line_len_ == 0; }
  // True while skipping junk, out of step with the stream (no echo found yet).
  bool lost() const { return state_ == State::kLost; }

 private:
  enum class State : std::uint8_t {
    kIdle,          // between replies, in step with the stream
    kLost,          // skipping junk until a plausible echo
    kStatus,        // echo seen, status line next
    kTimestamp,     // scan: timestamp line next
    kScanData,      // scan: data blocks
    kScanEnd,       // scan: empty line next
    kReplyLines,    // non-scan reply: data lines until the empty line
    kDiscardReply,  // rest of a rejected reply, until its empty line or an echo
  };

  void handle_line(std::string_view line, std::uint64_t off);
  void handle_overflow();
  void examine_between(std::string_view line, std::uint64_t off);
  void examine_discarded(std::string_view line, std::uint64_t off);
  void begin_reply(std::string_view echo, std::uint64_t off, bool from_lost);
  void on_status(std::string_view line, std::uint64_t off);
  void on_timestamp(std::string_view line, std::uint64_t off);
  void on_scan_data(std::string_view line, std::uint64_t off);
  void accept_data_line(std::size_t block);
  void on_scan_end(std::string_view line, std::uint64_t off);
  void on_reply_line(std::string_view line, std::uint64_t off);
  void deliver_scan();
  void deliver_reply();
  // Drops the current reply (its bytes so far count as skipped), reports why,
  // then looks at the failing line again: it may start the next reply.
  void reject(ScipErrorReason reason, std::string_view line, std::uint64_t off, bool scan);
  bool begin_reply_at_echo_tail(std::string_view line, std::uint64_t off, bool between);
  void abandon_candidate();
  void count_rejection(ScipErrorReason reason, bool scan);
  void skip_junk(std::uint64_t off, std::uint64_t n);
  void end_junk_run();
  void report(ScipErrorReason reason, std::uint64_t off, std::uint64_t length, bool rejected);

  ScipListener& listener_;
  ScipCounters counters_;
  State state_ = State::kIdle;
  std::uint64_t offset_ = 0;  // bytes fed so far

  char line_buf_[kMaxLineLength] = {};
  std::size_t line_len_ = 0;
  std::uint64_t line_start_ = 0;

  // Junk run (state kLost): where it started and how long it is.
  std::uint64_t junk_start_ = 0;
  std::uint64_t junk_len_ = 0;

  // Current reply.
  ScipReplyInfo info_;
  char echo_buf_[kMaxEchoLength] = {};
  char status_buf_[2] = {};
  std::uint64_t reply_bytes_ = 0;  // bytes of the current reply accepted so far
  bool candidate_from_lost_ = false;  // echo found while lost, not yet confirmed
  bool after_discard_ = false;        // a rejected reply just ended; no echo since
  bool candidate_after_discard_ = false;
  int data_line_index_ = 0;

  // Scan data.
  int chars_per_value_ = 3;
  std::size_t expected_chars_ = 0;
  std::size_t received_chars_ = 0;
  char data_buf_[kMaxScanChars + kDecodePadding] = {};
  Scan scan_;
  // Values of scan_ from these indices on are 0 (what the last scan left).
  int range_zero_from_ = 0;
  int intensity_zero_from_ = 0;

  // Non-scan reply lines: payloads copied here, views into it.
  char text_buf_[kMaxReplyLines * kMaxLineLength] = {};
  std::size_t text_len_ = 0;
  ScipReplyLines lines_;
};

}  // namespace slant::hokuyo
