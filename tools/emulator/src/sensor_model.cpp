#include "slant/emulator/sensor_model.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "slant/hokuyo/encoder.hpp"
#include "slant/hokuyo/encoding.hpp"
#include "slant/hokuyo/reply.hpp"

namespace slant::emulator {

using hokuyo::CommandMatch;
using hokuyo::ScipCommand;
using hokuyo::ScipReplyInfo;

char* OutputQueue::reserve(std::size_t n) {
  if (!has_room(n)) return nullptr;
  if (kCapacity - end_ < n) {
    // Move what is left to the front (rare: the host reads whole replies).
    std::memmove(buf_.data(), buf_.data() + begin_, size());
    end_ -= begin_;
    begin_ = 0;
  }
  return buf_.data() + end_;
}

void OutputQueue::consume(std::size_t n) {
  consumed_ += std::min(n, size());
  begin_ += std::min(n, size());
  if (begin_ == end_) begin_ = end_ = 0;
}

namespace {

constexpr std::int64_t kRbPairWindowNs = 1'000'000'000;
constexpr int kRearSteps = 180;

std::int64_t floor_div(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

bool all_digits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

int to_int(std::string_view s) {
  int v = 0;
  for (char c : s) v = v * 10 + (c - '0');
  return v;
}

// Synthetic reflectivity for ME: strong when near, weak far away.
std::uint32_t intensity_of(std::uint32_t range_mm, int dmin) {
  if (static_cast<int>(range_mm) < dmin) return 0;
  return static_cast<std::uint32_t>(
      std::lround(500.0 + 20000.0 * std::exp(-static_cast<double>(range_mm) / 8000.0)));
}

}  // namespace

SensorModel::SensorModel(ModelConfig config) : cfg_(std::move(config)) {
  time_mode_ = cfg_.start_in_time_mode;
}

std::uint32_t SensorModel::sensor_time_ms(std::int64_t t_ns) const {
  const std::int64_t dt = t_ns - clock_zero_ns_;
  const std::int64_t drift = std::llround(static_cast<double>(dt) * cfg_.clock_drift_ppm * 1e-6);
  const std::int64_t base = clock_zero_ns_ == 0 ? cfg_.clock_at_zero_ms : 0;
  return static_cast<std::uint32_t>(base + floor_div(dt + drift, 1'000'000)) & 0xFFFFFFu;
}

void SensorModel::receive(const char* data, std::size_t n, std::int64_t t_ns) {
  for (std::size_t i = 0; i < n; ++i) {
    const char c = data[i];
    if (c == '\n' || c == '\r') {
      const bool crlf_tail = c == '\n' && last_was_cr_;
      last_was_cr_ = c == '\r';
      if (crlf_tail) continue;
      if (!in_overflow_ && in_len_ > 0) command(std::string_view(in_.data(), in_len_), t_ns);
      in_len_ = 0;
      in_overflow_ = false;
      continue;
    }
    last_was_cr_ = false;
    if (in_len_ < in_.size()) {
      in_[in_len_++] = c;
    } else {
      in_overflow_ = true;  // no command is that long: dropped
    }
  }
  advance(t_ns);
}

void SensorModel::command(std::string_view line, std::int64_t t_ns) {
  if (cfg_.reply_latency_ns <= 0) {
    answer(line, t_ns);
    return;
  }
  const char c0 = line.size() > 0 ? line[0] : 0, c1 = line.size() > 1 ? line[1] : 0;
  for (int i = 0; i < n_pending_; ++i) {
    const Pending& p = pending_[static_cast<std::size_t>(i)];
    if (p.code[0] == c0 && p.code[1] == c1) {
      reply(line, "0B");  // the same command is still being answered
      return;
    }
  }
  if (n_pending_ == static_cast<int>(pending_.size())) {
    reply(line, "0B");
    return;
  }
  Pending& p = pending_[static_cast<std::size_t>(n_pending_++)];
  p.due_ns = t_ns + cfg_.reply_latency_ns;
  p.code[0] = c0;
  p.code[1] = c1;
  p.len = std::min(line.size(), p.line.size());
  std::memcpy(p.line.data(), line.data(), p.len);
}

void SensorModel::advance(std::int64_t t_ns) {
  while (n_pending_ > 0 && pending_[0].due_ns <= t_ns) {
    const Pending p = pending_[0];
    std::move(pending_.begin() + 1, pending_.begin() + n_pending_, pending_.begin());
    --n_pending_;
    answer(std::string_view(p.line.data(), p.len), t_ns);
  }
}

void SensorModel::reply(std::string_view echo, std::string_view status) {
  reply_lines(echo, status, nullptr, 0);
}

void SensorModel::reply_lines(std::string_view echo, std::string_view status,
                              const std::string_view* lines, int n) {
  constexpr std::size_t kMax = 2048;
  char* dst = out_.reserve(kMax);
  if (!dst) return;
  out_.commit(hokuyo::encode_reply(echo, status, lines, n, dst, kMax));
}

void SensorModel::stop_stream() {
  streaming_ = false;
  stalled_ = false;
  single_pending_ = false;
}

void SensorModel::answer(std::string_view line, std::int64_t t_ns) {
  ScipReplyInfo info;
  const CommandMatch match = hokuyo::parse_command_line(line, info);
  if (match == CommandMatch::kNone || info.command == ScipCommand::kUnknown) {
    reply(line, "0E");  // undefined command
    return;
  }
  const std::size_t semi = line.find(';');
  if (semi != std::string_view::npos && (info.tag.empty() || info.tag.size() > 16)) {
    reply(line, "0G");  // bad tag
    return;
  }
  const std::string_view body = line.substr(0, semi);
  if (time_mode_ && info.command != ScipCommand::kTM) {
    reply(line, "0E");  // only TM is understood in time-adjust mode
    return;
  }
  constexpr std::size_t kMax = 2048;
  switch (info.command) {
    case ScipCommand::kVV:
    case ScipCommand::kPP:
    case ScipCommand::kII: {
      if (body.size() != 2) {
        reply(line, "0C");
        return;
      }
      char* dst = out_.reserve(kMax);
      if (!dst) return;
      std::size_t n = 0;
      if (info.command == ScipCommand::kVV) {
        n = hokuyo::encode_vv_reply(line, cfg_.version, dst, kMax);
      } else if (info.command == ScipCommand::kPP) {
        n = hokuyo::encode_pp_reply(line, cfg_.params, dst, kMax);
      } else {
        hokuyo::SensorState st;
        st.model = cfg_.params.model + "(Hokuyo Automatic Co.,Ltd.)";
        st.laser_on = laser_on_;
        st.scan_rpm = cfg_.params.scan_rpm;
        st.time_ms = sensor_time_ms(t_ns);
        if (hardware_fault_[0]) st.status = "Hardware error";
        n = hokuyo::encode_ii_reply(line, st, dst, kMax);
      }
      out_.commit(n);
      return;
    }
    case ScipCommand::kBM:
      if (hardware_fault_[0]) {
        reply(line, "01");
      } else if (laser_on_) {
        reply(line, "02");
      } else {
        laser_on_ = true;
        reply(line, "00");
      }
      return;
    case ScipCommand::kQT:
      stop_stream();
      laser_on_ = false;
      reply(line, "00");
      return;
    case ScipCommand::kRS:
    case ScipCommand::kRT:
      stop_stream();
      laser_on_ = false;
      if (info.command == ScipCommand::kRS) {
        clock_zero_ns_ = t_ns;  // RS resets the timer too
        hardware_fault_[0] = 0;
      }
      reply(line, "00");
      return;
    case ScipCommand::kRB:
      if (last_rb_ns_ >= 0 && t_ns - last_rb_ns_ <= kRbPairWindowNs) {
        reply(line, "00");
        reboot(t_ns);  // the answer still goes out
      } else {
        last_rb_ns_ = t_ns;
        reply(line, "01");
      }
      return;
    case ScipCommand::kTM:
      if (!info.params_valid) {
        reply(line, "01");  // bad control code
      } else if (info.tm_code == 0) {
        if (time_mode_) {
          reply(line, "02");
        } else {
          stop_stream();
          time_mode_ = true;
          reply(line, "00");
        }
      } else if (info.tm_code == 1) {
        if (!time_mode_) {
          reply(line, "04");
        } else {
          char t[4];
          hokuyo::encode_chars(sensor_time_ms(t_ns), 4, t);
          const std::string_view l(t, 4);
          reply_lines(line, "00", &l, 1);
        }
      } else {
        if (!time_mode_) {
          reply(line, "03");
        } else {
          time_mode_ = false;
          reply(line, "00");
        }
      }
      return;
    case ScipCommand::kScip20:
      reply(line, "0E");  // natively SCIP 2.0
      return;
    case ScipCommand::kMD:
    case ScipCommand::kME:
    case ScipCommand::kMS:
    case ScipCommand::kGD:
    case ScipCommand::kGS:
      scan_command(line, body, t_ns);
      return;
    case ScipCommand::kUnknown:
      break;
  }
  reply(line, "0E");
}

void SensorModel::scan_command(std::string_view line, std::string_view body, std::int64_t t_ns) {
  const bool streaming = body[0] == 'M';
  if (body.size() != (streaming ? 15u : 12u)) {
    reply(line, "0C");
    return;
  }
  if (!all_digits(body.substr(2, 4))) return reply(line, "01");
  if (!all_digits(body.substr(6, 4))) return reply(line, "02");
  if (!all_digits(body.substr(10, 2))) return reply(line, "03");
  if (streaming && !all_digits(body.substr(12, 1))) return reply(line, "06");
  if (streaming && !all_digits(body.substr(13, 2))) return reply(line, "07");
  const int first = to_int(body.substr(2, 4)), last = to_int(body.substr(6, 4));
  int cluster = to_int(body.substr(10, 2));
  if (cluster == 0) cluster = 1;
  if (first < cfg_.params.amin || first > cfg_.params.amax || last > cfg_.params.amax) {
    return reply(line, "04");
  }
  if (last < first) return reply(line, "05");
  if (hardware_fault_[0]) return reply(line, std::string_view(hardware_fault_, 2));
  kind_ = body[1] == 'E' ? 'E' : body[1] == 'S' ? 'S' : 'D';
  first_ = first;
  last_ = last;
  cluster_ = cluster;
  request_len_ = std::min(line.size(), request_.size());
  std::memcpy(request_.data(), line.data(), request_len_);
  if (!streaming) {
    if (!laser_on_) return reply(line, "10");  // GD/GS need BM first
    streaming_ = false;
    single_pending_ = true;
    stream_start_ns_ = t_ns;
    return;  // answered with the next whole sweep
  }
  skip_ = to_int(body.substr(12, 1));
  remaining_ = to_int(body.substr(13, 2));
  forever_ = remaining_ == 0;
  skip_count_ = 0;
  laser_on_ = true;  // MD switches the laser on itself
  single_pending_ = false;
  streaming_ = true;
  stalled_ = false;
  stream_start_ns_ = t_ns;
  reply(line, "00");
}

bool SensorModel::sweep(std::int64_t t_step0_ns, const std::uint32_t* range_mm, SentScan* sent,
                        const std::uint32_t* intensity) {
  const bool single = single_pending_ && t_step0_ns >= stream_start_ns_;
  if (!single && (!streaming_ || stalled_ || t_step0_ns < stream_start_ns_)) return false;
  if (!single) {
    if (skip_count_ > 0) {
      --skip_count_;
      return false;
    }
    skip_count_ = skip_;
  }
  // Echo: the request, with the scans still to come in nn for a finite MD.
  char echo_buf[40];
  std::string_view echo(request_.data(), request_len_);
  if (!single && !forever_) {
    --remaining_;
    echo = hokuyo::scan_echo(echo, remaining_, echo_buf, sizeof echo_buf);
    if (remaining_ == 0) streaming_ = false;
  } else if (!single) {
    echo = hokuyo::scan_echo(echo, 0, echo_buf, sizeof echo_buf);
  }
  // A cluster reports its nearest valid range, or its first error code.
  const int count = hokuyo::scan_value_count(first_, last_, cluster_);
  std::uint64_t sum = 0;
  std::uint32_t front = 0;
  for (int i = 0; i < count; ++i) {
    const int s0 = first_ + i * cluster_;
    const int s1 = std::min(last_, s0 + cluster_ - 1);
    std::uint32_t v = range_mm[s0];
    int from = s0;  // the step whose value is sent
    for (int s = s0; s <= s1; ++s) {
      const std::uint32_t r = range_mm[s];
      const bool valid = static_cast<int>(r) >= cfg_.params.dmin_mm;
      const bool have_valid = static_cast<int>(v) >= cfg_.params.dmin_mm;
      if (valid && (!have_valid || r < v)) v = r, from = s;
    }
    if (kind_ == 'S') v = std::min<std::uint32_t>(v, hokuyo::max_encodable(2));
    const auto k = static_cast<std::size_t>(i);
    values_[k] = v;
    intensity_[k] = intensity ? (static_cast<int>(v) >= cfg_.params.dmin_mm ? std::min<std::uint32_t>(intensity[from], hokuyo::max_encodable(3)) : 0u)
                              : intensity_of(v, cfg_.params.dmin_mm);
    sum += v;
    if (s0 <= kFrontStep && kFrontStep <= s1) front = v;
  }
  const std::int64_t step_ns = cfg_.params.step_period_ns();
  const std::uint32_t stamp =
      sensor_time_ms(t_step0_ns - (cfg_.timestamp_at_rear ? kRearSteps * step_ns : 0));
  const int cpv = kind_ == 'S' ? 2 : 3;
  const std::size_t need = hokuyo::scan_reply_size(echo.size(), count, cpv, kind_ == 'E');
  char* dst = out_.reserve(need);
  if (single) single_pending_ = false;
  if (!dst) {
    ++scans_dropped_;
    return false;
  }
  out_.commit(hokuyo::encode_scan_reply(echo, single ? "00" : "99", stamp, values_.data(), count,
                                        cpv, kind_ == 'E' ? intensity_.data() : nullptr, dst,
                                        need));
  ++scans_sent_;
  if (sent) {
    sent->sensor_time_ms = stamp;
    sent->t_step0_ns = t_step0_ns;
    sent->first_step = first_;
    sent->last_step = last_;
    sent->cluster = cluster_;
    sent->count = count;
    sent->front_mm = front;
    sent->value_sum = sum;
    sent->intensity = kind_ == 'E';
  }
  return true;
}

void SensorModel::power_cycle(std::int64_t t_ns) {
  reboot(t_ns);
  in_len_ = 0;
  out_.clear();
}

void SensorModel::reboot(std::int64_t t_ns) {
  stop_stream();
  laser_on_ = false;
  time_mode_ = cfg_.start_in_time_mode;
  clock_zero_ns_ = t_ns;
  hardware_fault_[0] = 0;
  last_rb_ns_ = -1;
  n_pending_ = 0;
}

void SensorModel::host_gone() {
  stop_stream();
  laser_on_ = false;
  n_pending_ = 0;
  in_len_ = 0;
  out_.clear();
}

void SensorModel::fail_stream(std::string_view status) {
  if (!streaming_ || status.size() != 2) return;
  char echo_buf[40];
  const std::string_view echo =
      hokuyo::scan_echo(std::string_view(request_.data(), request_len_),
                        forever_ ? 0 : remaining_, echo_buf, sizeof echo_buf);
  reply(echo, status);
  stop_stream();
  const int code = (status[0] - '0') * 10 + (status[1] - '0');
  if (code >= 50 && code <= 97) {
    hardware_fault_[0] = status[0];
    hardware_fault_[1] = status[1];
  }
}

}  // namespace slant::emulator
