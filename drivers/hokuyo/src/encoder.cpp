#include "slant/hokuyo/encoder.hpp"

#include <cstdio>
#include <cstring>

#include "slant/hokuyo/encoding.hpp"

namespace slant::hokuyo {

namespace {

// Bounded appender: remembers if anything did not fit.
class Writer {
 public:
  Writer(char* out, std::size_t cap) : out_(out), cap_(cap) {}
  void put(char c) {
    if (len_ < cap_) {
      out_[len_] = c;
    } else {
      overflow_ = true;
    }
    ++len_;
  }
  void put(std::string_view s) {
    if (len_ + s.size() <= cap_) {
      std::memcpy(out_ + len_, s.data(), s.size());
    } else {
      overflow_ = true;
    }
    len_ += s.size();
  }
  // payload + sum char + LF
  void line_with_sum(std::string_view payload) {
    put(payload);
    put(sum_char(payload));
    put('\n');
  }
  std::size_t result() const { return overflow_ ? 0 : len_; }

 private:
  char* out_;
  std::size_t cap_;
  std::size_t len_ = 0;
  bool overflow_ = false;
};

bool is_info_payload(std::string_view line) {
  if (line.size() < 5 || line[4] != ':') return false;
  for (std::size_t i = 0; i < 4; ++i) {
    if (line[i] < 'A' || line[i] > 'Z') return false;
  }
  return true;
}

void header(Writer& w, std::string_view echo, std::string_view status) {
  w.put(echo);
  w.put('\n');
  w.line_with_sum(status);
}

// Formats "KEY:" + value into buf; returns the view.
template <typename... Args>
std::string_view format_line(char* buf, std::size_t cap, const char* fmt, Args... args) {
  const int n = std::snprintf(buf, cap, fmt, args...);
  if (n < 0) return {};
  return std::string_view(buf, static_cast<std::size_t>(n) < cap ? static_cast<std::size_t>(n)
                                                                  : cap - 1);
}

constexpr std::size_t kLineCap = 128;

}  // namespace

std::size_t encode_scan_reply(std::string_view echo, std::string_view status,
                              std::uint32_t sensor_time_ms, const std::uint32_t* ranges, int count,
                              int chars_per_value, const std::uint32_t* intensities, char* out,
                              std::size_t cap) {
  if (status.size() != 2 || (chars_per_value != 2 && chars_per_value != 3) || count < 0 ||
      (count > 0 && ranges == nullptr)) {
    return 0;
  }
  if (scan_reply_size(echo.size(), count, chars_per_value, intensities != nullptr) > cap) return 0;
  Writer w(out, cap);
  header(w, echo, status);
  char time_chars[4];
  encode_chars(sensor_time_ms & 0xFFFFFFu, 4, time_chars);
  w.line_with_sum(std::string_view(time_chars, 4));

  // Values go through a 64-char block that is flushed with its sum.
  char block[64];
  std::size_t used = 0;
  auto emit = [&](std::uint32_t v) {
    char chars[3];
    encode_chars(v, chars_per_value, chars);
    for (int k = 0; k < chars_per_value; ++k) {
      block[used++] = chars[k];
      if (used == sizeof block) {
        w.line_with_sum(std::string_view(block, used));
        used = 0;
      }
    }
  };
  for (int i = 0; i < count; ++i) {
    emit(ranges[i]);
    if (intensities) emit(intensities[i]);
  }
  if (used > 0) w.line_with_sum(std::string_view(block, used));
  w.put('\n');
  return w.result();
}

std::size_t encode_reply(std::string_view echo, std::string_view status,
                         const std::string_view* data_lines, int n_lines, char* out,
                         std::size_t cap) {
  if (status.size() != 2 || n_lines < 0 || (n_lines > 0 && data_lines == nullptr)) return 0;
  Writer w(out, cap);
  header(w, echo, status);
  for (int i = 0; i < n_lines; ++i) {
    const std::string_view line = data_lines[i];
    if (is_info_payload(line)) {
      w.put(line);
      w.put(';');
      w.put(sum_char(line));
      w.put('\n');
    } else {
      w.line_with_sum(line);
    }
  }
  w.put('\n');
  return w.result();
}

std::size_t encode_vv_reply(std::string_view echo, const VersionInfo& v, char* out,
                            std::size_t cap) {
  char b[5][kLineCap];
  const std::string_view lines[] = {
      format_line(b[0], kLineCap, "VEND:%s", v.vendor.c_str()),
      format_line(b[1], kLineCap, "PROD:%s", v.product.c_str()),
      format_line(b[2], kLineCap, "FIRM:%s", v.firmware.c_str()),
      format_line(b[3], kLineCap, "PROT:%s", v.protocol.c_str()),
      format_line(b[4], kLineCap, "SERI:%s", v.serial.c_str()),
  };
  return encode_reply(echo, "00", lines, 5, out, cap);
}

std::size_t encode_pp_reply(std::string_view echo, const SensorParameters& p, char* out,
                            std::size_t cap) {
  char b[8][kLineCap];
  const std::string_view lines[] = {
      format_line(b[0], kLineCap, "MODL:%s", p.model.c_str()),
      format_line(b[1], kLineCap, "DMIN:%d", p.dmin_mm),
      format_line(b[2], kLineCap, "DMAX:%d", p.dmax_mm),
      format_line(b[3], kLineCap, "ARES:%d", p.ares),
      format_line(b[4], kLineCap, "AMIN:%d", p.amin),
      format_line(b[5], kLineCap, "AMAX:%d", p.amax),
      format_line(b[6], kLineCap, "AFRT:%d", p.afrt),
      format_line(b[7], kLineCap, "SCAN:%d", p.scan_rpm),
  };
  return encode_reply(echo, "00", lines, 8, out, cap);
}

std::size_t encode_ii_reply(std::string_view echo, const SensorState& s, char* out,
                            std::size_t cap) {
  char b[7][kLineCap];
  const std::string_view lines[] = {
      format_line(b[0], kLineCap, "MODL:%s", s.model.c_str()),
      format_line(b[1], kLineCap, "LASR:%s", s.laser_on ? "ON" : "OFF"),
      format_line(b[2], kLineCap, "SCSP:%s(%d[rpm])", s.scan_rpm == 2400 ? "Initial" : "Changed",
                  s.scan_rpm),
      format_line(b[3], kLineCap, "MESM:%s", s.measure_mode.c_str()),
      format_line(b[4], kLineCap, "SBPS:%s", s.bit_rate.c_str()),
      format_line(b[5], kLineCap, "TIME:%06X", static_cast<unsigned>(s.time_ms & 0xFFFFFFu)),
      format_line(b[6], kLineCap, "STAT:%s", s.status.c_str()),
  };
  return encode_reply(echo, "00", lines, 7, out, cap);
}

std::size_t encode_tm1_reply(std::string_view echo, std::uint32_t sensor_time_ms, char* out,
                             std::size_t cap) {
  char t[4];
  encode_chars(sensor_time_ms & 0xFFFFFFu, 4, t);
  const std::string_view line(t, 4);
  return encode_reply(echo, "00", &line, 1, out, cap);
}

std::string_view scan_echo(std::string_view request, int remaining, char* out, std::size_t cap) {
  ScipReplyInfo info;
  if (parse_command_line(request, info) == CommandMatch::kNone ||
      !is_streaming_command(info.command) || request.size() < 15 || cap < request.size() ||
      remaining < 0 || remaining > 99) {
    return {};
  }
  std::memcpy(out, request.data(), request.size());
  out[13] = static_cast<char>('0' + remaining / 10);
  out[14] = static_cast<char>('0' + remaining % 10);
  return std::string_view(out, request.size());
}

}  // namespace slant::hokuyo
