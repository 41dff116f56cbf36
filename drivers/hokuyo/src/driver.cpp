#include "slant/hokuyo/driver.hpp"

#include <poll.h>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

namespace slant::hokuyo {

const char* state_name(DriverState s) {
  switch (s) {
    case DriverState::kClosed: return "closed";
    case DriverState::kConnecting: return "connecting";
    case DriverState::kStopping: return "stopping (QT)";
    case DriverState::kLeavingTimeMode: return "leaving time-adjust mode (TM2)";
    case DriverState::kResetting: return "resetting (RS)";
    case DriverState::kQueryVersion: return "reading version (VV)";
    case DriverState::kQueryParameters: return "reading parameters (PP)";
    case DriverState::kQueryState: return "reading state (II)";
    case DriverState::kSyncEnter: return "clock sync (TM0)";
    case DriverState::kSyncRead: return "clock sync (TM1)";
    case DriverState::kSyncLeave: return "clock sync (TM2)";
    case DriverState::kLaserOn: return "laser on (BM)";
    case DriverState::kStartStream: return "starting stream";
    case DriverState::kStreaming: return "streaming";
  }
  return "?";
}

const char* fault_name(DriverFault f) {
  switch (f) {
    case DriverFault::kNone: return "none";
    case DriverFault::kOpenFailed: return "open failed";
    case DriverFault::kTimeout: return "timeout";
    case DriverFault::kChecksumErrors: return "checksum errors";
    case DriverFault::kErrorStatus: return "error status";
    case DriverFault::kStreamStalled: return "stream stalled";
    case DriverFault::kUnplugged: return "unplugged";
    case DriverFault::kTcpReset: return "TCP reset";
    case DriverFault::kBadParameters: return "bad parameters";
    case DriverFault::kLinkError: return "link error";
  }
  return "?";
}

std::int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

namespace {

constexpr std::int64_t kConnectTimeoutNs = 2'000'000'000;
// A sensor answers QT within a scan period (the rest of the scan being sent
// first): scans of the old stream still coming this long after mean it did not.
constexpr std::int64_t kCommandUnheardNs = 60'000'000;
constexpr int kStepsRearToStep0 = 180;  // rear centre is 45 deg before step 0

bool is_hardware_fault(std::string_view status) {
  if (status.size() != 2 || status[0] < '0' || status[0] > '9' || status[1] < '0' ||
      status[1] > '9') {
    return false;
  }
  const int code = (status[0] - '0') * 10 + (status[1] - '0');
  return code >= 50 && code <= 97;
}

}  // namespace

HokuyoDriver::HokuyoDriver(std::unique_ptr<Transport> transport, DriverConfig config,
                           DriverListener& listener)
    : transport_(std::move(transport)), cfg_(config), listener_(listener), parser_(*this) {
  if (!cfg_.clock) cfg_.clock = &monotonic_ns;
  if (cfg_.sync_round_trips > ClockSync::kMaxSamples) cfg_.sync_round_trips = ClockSync::kMaxSamples;
  backoff_ns_ = cfg_.reopen_backoff_min_ns;
}

HokuyoDriver::~HokuyoDriver() { stop(); }

std::int64_t HokuyoDriver::stamp_now() const { return cfg_.clock(); }

void HokuyoDriver::stop() {
  if (transport_->is_open()) {
    static const char kQt[] = "QT\n";
    transport_->write(kQt, sizeof kQt - 1);  // best effort: leave the laser off
    transport_->close();
  }
  stopped_ = true;
  awaiting_ = false;
  tx_len_ = 0;
  state_ = DriverState::kClosed;
}

void HokuyoDriver::emit(DriverEvent::Kind kind, DriverFault f, std::int64_t now, const char* fmt,
                        va_list args) {
  DriverEvent e;
  e.kind = kind;
  e.fault = f;
  e.state = state_;
  e.t_ns = now;
  const int n = std::snprintf(e.text, sizeof e.text, "%s: ", transport_->name().c_str());
  if (n > 0 && static_cast<std::size_t>(n) < sizeof e.text) {
    std::vsnprintf(e.text + n, sizeof e.text - static_cast<std::size_t>(n), fmt, args);
  }
  listener_.on_event(e);
}

void HokuyoDriver::fault(DriverFault f, std::int64_t now, const char* fmt, ...) {
  last_fault_ = f;
  ++stats_.faults[static_cast<std::size_t>(f)];
  va_list args;
  va_start(args, fmt);
  emit(DriverEvent::Kind::kFault, f, now, fmt, args);
  va_end(args);
}

void HokuyoDriver::note(std::int64_t now, const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  emit(DriverEvent::Kind::kNote, DriverFault::kNone, now, fmt, args);
  va_end(args);
}

std::int64_t HokuyoDriver::next_deadline_ns() const {
  switch (state_) {
    case DriverState::kClosed: return reopen_at_ns_;
    case DriverState::kConnecting: return connect_deadline_ns_;
    case DriverState::kStreaming:
      return std::max(last_scan_ns_, last_frame_ns_) + cfg_.stall_timeout_ns;
    default:
      if (!awaiting_) return 0;
      if (answer_damaged_ && retries_left_ > 0) {
        return std::min(reply_deadline_ns_, last_rx_ns_ + cfg_.retry_quiet_ns);
      }
      return reply_deadline_ns_;
  }
}

// ---- link ---------------------------------------------------------------

void HokuyoDriver::try_open(std::int64_t now) {
  const IoResult r = transport_->open();
  if (r.status == IoStatus::kOk) {
    opened(now);
    return;
  }
  if (r.status == IoStatus::kInProgress) {
    state_ = DriverState::kConnecting;
    connect_deadline_ns_ = now + kConnectTimeoutNs;
    return;
  }
  if (!open_failure_reported_) {
    fault(DriverFault::kOpenFailed, now, "cannot open (%s: %s); retrying",
          io_status_name(r.status), std::strerror(r.errno_value));
    open_failure_reported_ = true;
  }
  schedule_reopen(now);
}

void HokuyoDriver::schedule_reopen(std::int64_t now) {
  transport_->close();
  state_ = DriverState::kClosed;
  awaiting_ = false;
  tx_len_ = 0;
  reopen_at_ns_ = now + backoff_ns_;
  backoff_ns_ = std::min(backoff_ns_ * 2, cfg_.reopen_backoff_max_ns);
}

void HokuyoDriver::opened(std::int64_t now) {
  ++stats_.opens;
  if (open_failure_reported_) note(now, "opened again");
  open_failure_reported_ = false;
  parser_.reset();
  unwrapper_.reset();
  recovery_level_ = 0;
  tx_len_ = 0;
  // Whatever the sensor was doing (streaming, TM mode), stop it first.
  send("QT", DriverState::kStopping, now);
}

void HokuyoDriver::link_lost(DriverFault f, const IoResult& r, std::int64_t now) {
  fault(f, now, "link lost in state '%s' (%s: %s); reopening", state_name(state_),
        io_status_name(r.status), r.errno_value ? std::strerror(r.errno_value) : "closed by peer");
  backoff_ns_ = cfg_.reopen_backoff_min_ns;
  schedule_reopen(now);
  open_failure_reported_ = true;  // the fault was said; a failing reopen need not repeat it
}

void HokuyoDriver::flush_tx() {
  if (tx_len_ == 0 || !transport_->is_open()) return;
  const IoResult r = transport_->write(tx_.data(), tx_len_);
  if (r.status != IoStatus::kOk) {
    link_lost(r.status == IoStatus::kReset ? DriverFault::kTcpReset
              : r.status == IoStatus::kUnplugged ? DriverFault::kUnplugged
                                                 : DriverFault::kLinkError,
              r, stamp_now());
    return;
  }
  std::memmove(tx_.data(), tx_.data() + r.bytes, tx_len_ - r.bytes);
  tx_len_ -= r.bytes;
}

void HokuyoDriver::send(const char* command, DriverState next, std::int64_t now) {
  const std::size_t n = std::strlen(command);
  if (n + 1 > sent_.size() || tx_len_ + n + 1 > tx_.size()) return;  // cannot happen: fixed commands
  std::memcpy(sent_.data(), command, n);
  sent_len_ = n;
  std::memcpy(tx_.data() + tx_len_, command, n);
  tx_[tx_len_ + n] = '\n';
  tx_len_ += n + 1;
  state_ = next;
  awaiting_ = true;
  retries_left_ = cfg_.command_retries;
  answer_damaged_ = false;
  last_answer_hash_ = 0;
  sent_at_ns_ = stamp_now();
  reply_deadline_ns_ = now + cfg_.reply_timeout_ns;
  flush_tx();
}

// The command in flight once more (its answer came damaged); the time-out
// starts again.
void HokuyoDriver::resend(std::int64_t now) {
  if (tx_len_ + sent_len_ + 1 > tx_.size()) return;
  std::memcpy(tx_.data() + tx_len_, sent_.data(), sent_len_);
  tx_[tx_len_ + sent_len_] = '\n';
  tx_len_ += sent_len_ + 1;
  --retries_left_;
  ++stats_.command_retries;
  answer_damaged_ = false;
  sent_at_ns_ = stamp_now();
  reply_deadline_ns_ = now + cfg_.reply_timeout_ns;
  flush_tx();
}

// The old stream still runs long after QT or RS went out: the command was not
// heard (sent to a sensor that hung and has come back, say): ask again.
void HokuyoDriver::stream_goes_on() {
  if (awaiting_ && (state_ == DriverState::kStopping || state_ == DriverState::kResetting) &&
      read_stamp_ns_ - sent_at_ns_ > kCommandUnheardNs) {
    answer_damaged();
  }
}

// Damage where the answer to the command in flight should be.
void HokuyoDriver::answer_damaged() {
  if (!awaiting_ || state_ == DriverState::kStreaming) return;
  if (!answer_damaged_) ++stats_.replies_damaged;
  answer_damaged_ = true;
}

bool HokuyoDriver::reply_matches(const ScipReplyInfo& info) const {
  return awaiting_ && info.echo == std::string_view(sent_.data(), sent_len_);
}

// ---- poll -----------------------------------------------------------------

int HokuyoDriver::poll(std::int64_t now) {
  if (stopped_) return 0;
  const std::uint64_t before = stats_.scans_delivered;
  switch (state_) {
    case DriverState::kClosed:
      if (now >= reopen_at_ns_) try_open(now);
      break;
    case DriverState::kConnecting: {
      const IoResult r = transport_->finish_open();
      if (r.status == IoStatus::kOk) {
        opened(now);
      } else if (r.status != IoStatus::kInProgress || now > connect_deadline_ns_) {
        if (!open_failure_reported_) {
          fault(DriverFault::kOpenFailed, now, "cannot connect (%s: %s); retrying",
                io_status_name(r.status),
                r.errno_value ? std::strerror(r.errno_value) : "timed out");
          open_failure_reported_ = true;
        }
        schedule_reopen(now);
      }
      break;
    }
    default:
      break;
  }
  if (state_ != DriverState::kClosed && state_ != DriverState::kConnecting) {
    flush_tx();
    if (state_ == DriverState::kSyncRead || state_ == DriverState::kSyncEnter ||
        state_ == DriverState::kSyncLeave) {
      // Time each TM round trip at the moment its answer arrives.
      const std::int64_t until = stamp_now() + cfg_.sync_block_ns;
      while (transport_->is_open() &&
             (state_ == DriverState::kSyncRead || state_ == DriverState::kSyncEnter ||
              state_ == DriverState::kSyncLeave)) {
        const std::int64_t left = until - stamp_now();
        if (left <= 0) break;
        read_available(now, left);
      }
    } else {
      read_available(now, cfg_.max_block_ns);
    }
    if (transport_->is_open()) check_deadlines(now);
  }
  return static_cast<int>(stats_.scans_delivered - before);
}

// Reads what is there (up to max_bytes_per_poll), waiting at most wait_ns for
// the first byte. Each chunk is stamped right after its read.
int HokuyoDriver::read_available(std::int64_t now, std::int64_t wait_ns) {
  std::size_t total = 0;
  bool waited = wait_ns <= 0;
  while (transport_->is_open() && total < cfg_.max_bytes_per_poll) {
    const IoResult r = transport_->read(rx_.data(), rx_.size());
    if (r.status == IoStatus::kOk) {
      read_stamp_ns_ = stamp_now();
      last_rx_ns_ = read_stamp_ns_;
      total += r.bytes;
      parser_.feed(rx_.data(), r.bytes);
      if (parser_.lost()) answer_damaged();  // junk where an answer should be
      if (!awaiting_ || state_ == DriverState::kStreaming) waited = true;  // got what we wanted
      continue;
    }
    if (r.status == IoStatus::kWouldBlock) {
      if (waited || !awaiting_) break;
      waited = true;
      pollfd p{transport_->fd(), POLLIN, 0};
      const std::int64_t ms = (wait_ns + 999'999) / 1'000'000;
      ::poll(&p, 1, static_cast<int>(std::min<std::int64_t>(ms, 1000)));
      continue;
    }
    link_lost(r.status == IoStatus::kReset ? DriverFault::kTcpReset
              : r.status == IoStatus::kUnplugged ? DriverFault::kUnplugged
                                                 : DriverFault::kLinkError,
              r, now);
    break;
  }
  return static_cast<int>(total);
}

void HokuyoDriver::check_deadlines(std::int64_t now) {
  if (state_ == DriverState::kStreaming) {
    // Damaged frames are frames: only silence (or framing lost) is a stall.
    const std::int64_t life = std::max(last_scan_ns_, last_frame_ns_);
    if (now - life > cfg_.stall_timeout_ns) {
      if (now - last_scan_ns_ > now - life + 1'000'000) {
        fault(DriverFault::kStreamStalled, now,
              "no frame for %lld ms (last intact scan %lld ms ago); restarting the stream",
              static_cast<long long>((now - life) / 1'000'000),
              static_cast<long long>((now - last_scan_ns_) / 1'000'000));
      } else {
        fault(DriverFault::kStreamStalled, now, "no scan for %lld ms; restarting the stream",
              static_cast<long long>((now - life) / 1'000'000));
      }
      recover(now);
      return;
    }
    if (now - reject_window_start_ns_ > 1'000'000'000) {
      // The checksum fault is said once per noisy episode: again only after a
      // second at or below the threshold.
      if (rejects_in_window_ <= cfg_.rejected_per_second_fault) reject_fault_reported_ = false;
      reject_window_start_ns_ = now;
      rejects_in_window_ = 0;
    }
    return;
  }
  if (awaiting_ && answer_damaged_ && retries_left_ > 0 && now <= reply_deadline_ns_ &&
      now - last_rx_ns_ >= cfg_.retry_quiet_ns) {
    resend(now);
    return;
  }
  if (awaiting_ && now > reply_deadline_ns_) {
    fault(DriverFault::kTimeout, now, "no answer to '%.*s' within %lld ms (state '%s')",
          static_cast<int>(sent_len_), sent_.data(),
          static_cast<long long>(cfg_.reply_timeout_ns / 1'000'000), state_name(state_));
    recover(now);
  }
}

// Recovery ladder: QT, then RS, then reopen the link.
void HokuyoDriver::recover(std::int64_t now) {
  ++stats_.restarts;
  ++recovery_level_;
  if (recovery_level_ <= 2) {
    send("QT", DriverState::kStopping, now);
  } else if (recovery_level_ == 3) {
    send("RS", DriverState::kResetting, now);
  } else {
    note(now, "no recovery by QT/RS; reopening the link");
    backoff_ns_ = cfg_.reopen_backoff_min_ns;
    schedule_reopen(now);
  }
}

// ---- replies --------------------------------------------------------------

void HokuyoDriver::on_reply(const ScipReplyInfo& info, const ScipReplyLines& lines) {
  const std::int64_t now = read_stamp_ns_;
  const bool mine = reply_matches(info);
  if (!mine && awaiting_ && state_ != DriverState::kStreaming &&
      !is_streaming_command(info.command)) {
    // A garbled echo: of no command we know, or of ours with other characters.
    ScipReplyInfo sent;
    parse_command_line(std::string_view(sent_.data(), sent_len_), sent);
    if (info.command == ScipCommand::kUnknown || info.command == sent.command) answer_damaged();
  }
  if (!mine) {
    // A streaming error status arrives with the MD echo while streaming.
    if (state_ == DriverState::kStreaming && is_streaming_command(info.command) && !info.ok() &&
        info.echo.substr(0, 13) == std::string_view(request_.data(), request_len_).substr(0, 13)) {
      fault(DriverFault::kErrorStatus, now, "stream stopped with status %.*s%s",
            static_cast<int>(info.status.size()), info.status.data(),
            is_hardware_fault(info.status) ? " (hardware fault); resetting" : "; restarting");
      if (is_hardware_fault(info.status)) recovery_level_ = std::max(recovery_level_, 2);
      recover(now);
    }
    return;
  }
  if (state_ == DriverState::kQueryVersion || state_ == DriverState::kQueryParameters ||
      state_ == DriverState::kQueryState) {
    // An info line with a wrong sum: damage, or the firmware's habit. Asked
    // again; the same answer twice is the firmware's and is taken.
    std::uint32_t hash = 2166136261u;
    bool bad_sum = false;
    for (int i = 0; i < lines.size(); ++i) {
      if (!lines[i].sum_ok) bad_sum = true;
      for (const char c : lines[i].payload) {
        hash = (hash ^ static_cast<unsigned char>(c)) * 16777619u;
      }
    }
    if (bad_sum && retries_left_ > 0 && hash != last_answer_hash_) {
      ++stats_.replies_damaged;
      last_answer_hash_ = hash;  // (resend() keeps it)
      resend(now);
      return;
    }
  }
  awaiting_ = false;
  switch (state_) {
    case DriverState::kStopping:
    case DriverState::kResetting:
      if (info.status_is("0E") && state_ == DriverState::kStopping) {
        note(now, "QT answered 0E: the sensor was left in time-adjust mode; sending TM2");
        send("TM2", DriverState::kLeavingTimeMode, now);
        return;
      }
      if (state_ == DriverState::kResetting) {
        send("QT", DriverState::kStopping, now);
        return;
      }
      send("VV", DriverState::kQueryVersion, now);
      return;
    case DriverState::kLeavingTimeMode:
      send("QT", DriverState::kStopping, now);
      return;
    case DriverState::kQueryVersion:
      listener_.on_reply(info, lines);
      if (!info.ok() || !parse_version_info(lines, version_).ok) {
        note(now, "VV answered status %.*s without a full version; going on",
             static_cast<int>(info.status.size()), info.status.data());
      }
      send("PP", DriverState::kQueryParameters, now);
      return;
    case DriverState::kQueryParameters: {
      listener_.on_reply(info, lines);
      const InfoParseResult r = parse_sensor_parameters(lines, params_);
      if (!info.ok() || !r.ok) {
        fault(DriverFault::kBadParameters, now, "PP unusable (status %.*s, %.*s %.*s)",
              static_cast<int>(info.status.size()), info.status.data(),
              static_cast<int>(r.key.size()), r.key.data(), static_cast<int>(r.why.size()),
              r.why.data());
        schedule_reopen(now);
        return;
      }
      has_params_ = true;
      first_step_ = cfg_.first_step < 0 ? params_.amin : cfg_.first_step;
      last_step_ = cfg_.last_step < 0 ? params_.amax : cfg_.last_step;
      cluster_ = std::max(1, cfg_.cluster);
      if (first_step_ < params_.amin || last_step_ > params_.amax || first_step_ > last_step_ ||
          cluster_ > 99) {
        fault(DriverFault::kBadParameters, now,
              "requested steps %d..%d (cluster %d) outside the sensor's %d..%d", first_step_,
              last_step_, cluster_, params_.amin, params_.amax);
        stopped_ = true;  // configuration error: retrying cannot help
        transport_->close();
        state_ = DriverState::kClosed;
        return;
      }
      send("II", DriverState::kQueryState, now);
      return;
    }
    case DriverState::kQueryState:
      listener_.on_reply(info, lines);
      after_state_query(now);
      return;
    case DriverState::kSyncEnter:
      if (info.status_is("00") || info.status_is("02")) {
        sync_.clear();
        send("TM1", DriverState::kSyncRead, now);
      } else {
        note(now, "TM0 answered %.*s: streaming without clock sync",
             static_cast<int>(info.status.size()), info.status.data());
        start_laser(now);
      }
      return;
    case DriverState::kSyncRead: {
      std::uint32_t t = 0;
      if (info.ok() && parse_tm1_time(lines, t)) {
        last_tm_ms_ = unwrapper_.unwrap(t);
        sync_.add(sent_at_ns_, read_stamp_ns_, last_tm_ms_);
      }
      if (sync_.samples() < cfg_.sync_round_trips) {
        send("TM1", DriverState::kSyncRead, now);
      } else {
        send("TM2", DriverState::kSyncLeave, now);
      }
      return;
    }
    case DriverState::kSyncLeave: {
      std::int64_t offset = 0;
      has_sync_ = sync_.offset_ns(cfg_.max_round_trip_ns, offset, &stats_.sync_samples_used,
                                  &stats_.sync_shortest_round_trip_ns);
      if (has_sync_) {
        sync_offset_ns_ = offset;
        sync_sensor_ms_ = last_tm_ms_;  // the offset holds at the last reading
      } else {
        note(now, "no TM1 round trip under %lld ms: streaming without clock sync",
             static_cast<long long>(cfg_.max_round_trip_ns / 1'000'000));
      }
      start_laser(now);
      return;
    }
    case DriverState::kLaserOn:
      if (info.status_is("00") || info.status_is("02")) {
        start_stream(now);
      } else {
        fault(DriverFault::kErrorStatus, now, "BM answered %.*s (laser malfunction); resetting",
              static_cast<int>(info.status.size()), info.status.data());
        recovery_level_ = std::max(recovery_level_, 2);
        recover(now);
      }
      return;
    case DriverState::kStartStream:
      if (info.status_is("00")) {
        begin_streaming(now);
      } else {
        fault(DriverFault::kErrorStatus, now, "%.*s answered status %.*s; restarting",
              static_cast<int>(request_len_), request_.data(),
              static_cast<int>(info.status.size()), info.status.data());
        recover(now);
      }
      return;
    default:
      listener_.on_reply(info, lines);
      return;
  }
}

void HokuyoDriver::begin_streaming(std::int64_t now) {
  awaiting_ = false;
  state_ = DriverState::kStreaming;
  last_scan_ns_ = now;
  last_frame_ns_ = now;
  streaming_since_ns_ = now;
  reject_window_start_ns_ = now;
  rejects_in_window_ = 0;
  const std::int64_t sweep_ns =
      static_cast<std::int64_t>(last_step_ + 1) * params_.step_period_ns();
  scan_clock_.start(has_sync_, sync_offset_ns_, sync_sensor_ms_, sweep_ns + cfg_.transfer_delay_ns);
  backoff_ns_ = cfg_.reopen_backoff_min_ns;
  DriverEvent e;
  e.kind = DriverEvent::Kind::kStreaming;
  e.state = state_;
  e.t_ns = now;
  std::snprintf(e.text, sizeof e.text, "%s: streaming %.*s", transport_->name().c_str(),
                static_cast<int>(request_len_), request_.data());
  listener_.on_event(e);
}

void HokuyoDriver::after_state_query(std::int64_t now) {
  has_sync_ = false;
  // A new epoch of sensor time (it may have rebooted): the TM readings anchor it.
  unwrapper_.reset();
  if (cfg_.sync_clock) {
    send("TM0", DriverState::kSyncEnter, now);
  } else {
    start_laser(now);
  }
}

void HokuyoDriver::start_laser(std::int64_t now) { send("BM", DriverState::kLaserOn, now); }

void HokuyoDriver::start_stream(std::int64_t now) {
  const int n = std::snprintf(request_.data(), request_.size(), "%s%04d%04d%02d000",
                              cfg_.intensity ? "ME" : "MD", first_step_, last_step_, cluster_);
  request_len_ = n > 0 ? static_cast<std::size_t>(n) : 0;
  send(request_.data(), DriverState::kStartStream, now);
}

void HokuyoDriver::on_scan(const Scan& scan, const ScipReplyInfo& info) {
  const bool ours =
      info.echo.substr(0, 13) == std::string_view(request_.data(), request_len_).substr(0, 13);
  if (ours && state_ == DriverState::kStartStream && awaiting_) {
    // A scan of the stream asked for: it runs, its 00 answer was lost.
    answer_damaged();
    begin_streaming(read_stamp_ns_);
  }
  if (state_ != DriverState::kStreaming || !ours) {
    ++stats_.scans_ignored;  // leftovers of an earlier stream
    stream_goes_on();
    return;
  }
  const std::int64_t sensor_ms = unwrapper_.unwrap(scan.sensor_time_ms);
  scan_clock_.add_scan(sensor_ms, read_stamp_ns_);
  out_ = scan;
  const std::int64_t step_ns = params_.step_period_ns();
  out_.step_period_ns = step_ns;
  out_.t_step0_ns = scan_clock_.event_time_ns(sensor_ms) +
                    (cfg_.timestamp_at_rear ? kStepsRearToStep0 * step_ns : 0);
  last_scan_ns_ = read_stamp_ns_;
  last_frame_ns_ = read_stamp_ns_;
  if (read_stamp_ns_ - streaming_since_ns_ > 2'000'000'000) recovery_level_ = 0;
  stats_.clock_offset_ns = scan_clock_.offset_ns(sensor_ms);
  stats_.drift_ppm = scan_clock_.drift_ppm();
  ++stats_.scans_delivered;
  listener_.on_scan(out_);
}

void HokuyoDriver::on_error(const ScipError& error) {
  if (state_ != DriverState::kStreaming) {
    // While a command waits: damaged replies and junk are its answer, damaged.
    // Damaged scans are leftovers of an earlier stream, except when the stream
    // was just asked for: then they are its first frames.
    const bool scan = is_scan_command(error.command);
    if (error.reason == ScipErrorReason::kInfoSum) return;
    if (!error.rejected || !scan || state_ == DriverState::kStartStream) answer_damaged();
    if (scan && error.rejected) stream_goes_on();
    return;
  }
  if (error.reason == ScipErrorReason::kJunkSkipped) {
    // Bytes that framed nothing: an echo lost to damage. A sign of life, but
    // not a frame boundary.
    ++stats_.scans_damaged;
    return;
  }
  if (!error.rejected || !is_scan_command(error.command)) return;
  // A damaged frame of the stream: never delivered, but the stream lives.
  ++stats_.scans_damaged;
  last_frame_ns_ = read_stamp_ns_;
  ++rejects_in_window_;
  if (rejects_in_window_ > cfg_.rejected_per_second_fault && !reject_fault_reported_) {
    reject_fault_reported_ = true;
    fault(DriverFault::kChecksumErrors, read_stamp_ns_,
          "%d scans rejected within 1 s (last: %.*s at byte %llu)", rejects_in_window_,
          static_cast<int>(reason_name(error.reason).size()), reason_name(error.reason).data(),
          static_cast<unsigned long long>(error.offset));
  }
}

}  // namespace slant::hokuyo
