// fuzz-make-seeds OUT_DIR: writes the seed corpora of the fuzz targets
// (fuzz/corpus/<target>/) from the project's own encoders, so the seeds are
// exactly what the sensor, the autopilot and the recorder produce. Run once
// by hand when a format changes; the files are checked in.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "slant/config_file.hpp"
#include "slant/hokuyo/encoder.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/slog/writer.hpp"

namespace fs = std::filesystem;

namespace {

void write(const fs::path& path, const void* data, std::size_t n) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}
void write(const fs::path& path, const std::string& text) { write(path, text.data(), text.size()); }

// A scan over flat ground seen from 3 m with the mount tilted 12 deg.
std::vector<std::uint32_t> ranges(int count) {
  std::vector<std::uint32_t> r(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    const double alpha = (i - 540) * 0.25 * 3.14159265358979 / 180.0;
    const double down = std::cos(alpha) * std::sin(12.0 * 3.14159265358979 / 180.0);
    r[static_cast<std::size_t>(i)] = down > 0.1 ? static_cast<std::uint32_t>(3000.0 / down) : 1u;
  }
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz-make-seeds OUT_DIR\n");
    return 2;
  }
  const fs::path out = argv[1];
  using namespace slant::hokuyo;
  std::vector<char> buf(65536);

  // SCIP: the first byte is the fuzzer's chunk size, the rest the stream.
  auto scip = [&](const std::string& name, std::uint8_t chunk, const std::string& stream) {
    std::string s(1, static_cast<char>(chunk));
    write(out / "scip_parser" / name, s + stream);
  };
  const std::vector<std::uint32_t> r = ranges(1081);
  std::array<char, 64> echo{};
  const std::string_view md = scan_echo("MD0000108001000", 0, echo.data(), echo.size());
  std::size_t n = encode_scan_reply(md, "99", 123456, r.data(), 1081, 3, nullptr, buf.data(), buf.size());
  const std::string md_full(buf.data(), n);
  scip("md-1081-steps", 255, md_full);
  scip("md-two-scans-split-63", 62, md_full + md_full);
  n = encode_scan_reply("MD0500052001001;tag", "99", 42, r.data() + 500, 21, 3, nullptr, buf.data(), buf.size());
  scip("md-21-steps-tag", 7, std::string(buf.data(), n));
  n = encode_scan_reply("MS0000108001000", "99", 77, r.data(), 1081, 2, nullptr, buf.data(), buf.size());
  scip("ms-2-char", 100, std::string(buf.data(), n));
  std::vector<std::uint32_t> intensity(1081, 2000);
  n = encode_scan_reply("ME0000108001000", "99", 78, r.data(), 1081, 3, intensity.data(), buf.data(), buf.size());
  scip("me-intensity", 200, std::string(buf.data(), n));
  n = encode_scan_reply("GD0000108001", "00", 79, r.data(), 1081, 3, nullptr, buf.data(), buf.size());
  scip("gd-single", 255, std::string(buf.data(), n));
  n = encode_vv_reply("VV", VersionInfo{}, buf.data(), buf.size());
  const std::string vv(buf.data(), n);
  n = encode_pp_reply("PP", SensorParameters{}, buf.data(), buf.size());
  scip("vv-pp", 31, vv + std::string(buf.data(), n));
  n = encode_ii_reply("II", SensorState{}, buf.data(), buf.size());
  scip("ii", 255, std::string(buf.data(), n));
  n = encode_reply("MD0000108001000", "0E", nullptr, 0, buf.data(), buf.size());
  scip("md-error-status-then-scan", 255, std::string(buf.data(), n) + md_full);
  scip("junk-then-scan", 128, "\x01\xff garbage\n\n" + md_full.substr(1000) + md_full);

  // MAVLink: one datagram per file, as the navigation link carries them.
  slant::mavlink::Sender v2(1, 1);
  slant::mavlink::Sender v1(1, 1, slant::mavlink::Protocol::kV1);
  auto* u = reinterpret_cast<std::uint8_t*>(buf.data());
  n = v2.encode_attitude(u, buf.size(), 1000, 0.01f, -0.02f, 1.5f);
  n += v2.encode_local_position_ned(u + n, buf.size() - n, 1000, 1.0f, 2.0f, -3.0f, 5.0f, 0.0f, 0.0f);
  write(out / "nav_decoder" / "attitude-position-v2", u, n);
  n = v1.encode_attitude(u, buf.size(), 1020, 0.0f, 0.0f, 0.0f);
  write(out / "nav_decoder" / "attitude-v1", u, n);
  n = v2.encode_attitude_quaternion(u, buf.size(), 1040, {1.0f, 0.0f, 0.0f, 0.0f});
  write(out / "nav_decoder" / "attitude-quaternion-v2", u, n);
  n = v2.encode_heartbeat(u, buf.size(), slant::mavlink::Heartbeat{});
  write(out / "nav_decoder" / "heartbeat", u, n);
  std::array<std::uint8_t, 32> key{};
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(i * 7 + 1);
  v2.enable_signing(key, 0, 1000);
  n = v2.encode_attitude(u, buf.size(), 1060, 0.0f, 0.1f, 0.2f);
  write(out / "nav_decoder" / "attitude-signed-fuzz-key", u, n);

  // SCIP driver (fuzz_scip_driver.cpp): an options byte, then (op, arg) pairs;
  // op 4 answers the driver's last command as the sensor does, 5 streams a
  // scan, 6 lets arg * 5 ms pass, 7 is a link event, 0..3 raw bytes follow.
  {
    auto driver_seed = [&](const std::string& name, std::uint8_t options,
                           const std::vector<std::uint8_t>& ops) {
      std::string s(1, static_cast<char>(options));
      s.append(ops.begin(), ops.end());
      write(out / "scip_driver" / name, s);
    };
    auto bring_up = [](bool sync) {
      std::vector<std::uint8_t> v = {4, 0, 4, 0, 4, 0, 4, 0};  // QT VV PP II
      if (sync) {
        v.insert(v.end(), {4, 0});                            // TM0
        for (int i = 0; i < 12; ++i) v.insert(v.end(), {4, 0});  // TM1 round trips
        v.insert(v.end(), {4, 0});                            // TM2
      }
      v.insert(v.end(), {4, 0, 4, 0});  // BM, MD/ME
      return v;
    };
    auto scans = [](std::vector<std::uint8_t> v, int count, std::uint8_t arg = 0) {
      for (int i = 0; i < count; ++i) v.insert(v.end(), {5, arg});
      return v;
    };
    driver_seed("sync-md-stream", 0, scans(bring_up(true), 8));
    driver_seed("nosync-me-stream", 1 | 2, scans(bring_up(false), 8));
    driver_seed("short-range-rear", 2 | 4 | 8, scans(bring_up(false), 4));
    // Bad sums until the rejection fault, a stall, then the recovery ladder.
    std::vector<std::uint8_t> faults = scans(scans(bring_up(false), 2), 8, 200);
    faults.insert(faults.end(), {6, 80, 4, 0, 4, 0, 4, 0, 4, 0, 4, 0, 4, 0});
    driver_seed("rejects-stall-recover", 2, scans(faults, 3));
    // QT answered 0E (left in time-adjust mode), TM2, QT again.
    driver_seed("qt-0e-tm2", 2, scans({4, 160, 4, 0, 4, 0, 4, 0, 4, 0, 4, 0, 4, 0, 4, 0}, 2));
    // Unplugged while streaming, reopened after the backoff, a failed open.
    std::vector<std::uint8_t> unplug = scans(bring_up(false), 2);
    unplug.insert(unplug.end(), {7, 0, 6, 20, 7, 4, 6, 40, 6, 80});
    unplug = scans(unplug, 0);
    const std::vector<std::uint8_t> again = bring_up(false);
    unplug.insert(unplug.end(), again.begin(), again.end());
    driver_seed("unplug-reopen", 2, scans(unplug, 2));
    // A streaming error status (hardware fault 50), then the timeout path.
    std::vector<std::uint8_t> status = scans(bring_up(false), 2);
    status.insert(status.end(), {6, 250, 6, 250});
    driver_seed("timeout-after-stream", 2, status);
    // The sensor's side as raw bytes only (op 0, arg = length - 1), no sync.
    std::string raw;
    auto raw_reply = [&](std::size_t len) { raw.append(buf.data(), len); };
    raw_reply(encode_reply("QT", "00", nullptr, 0, buf.data(), buf.size()));
    raw_reply(encode_vv_reply("VV", VersionInfo{}, buf.data(), buf.size()));
    raw_reply(encode_pp_reply("PP", SensorParameters{}, buf.data(), buf.size()));
    raw_reply(encode_ii_reply("II", SensorState{}, buf.data(), buf.size()));
    raw_reply(encode_reply("BM", "00", nullptr, 0, buf.data(), buf.size()));
    // The short step range (options bit 3): the driver asks for steps 500..580.
    raw_reply(encode_reply("MD0500058001000", "00", nullptr, 0, buf.data(), buf.size()));
    const std::string_view short_echo = scan_echo("MD0500058001000", 0, echo.data(), echo.size());
    for (std::uint32_t t = 100; t < 150; t += 25) {
      raw_reply(encode_scan_reply(short_echo, "99", t, r.data() + 500, 81, 3, nullptr, buf.data(),
                                  buf.size()));
    }
    std::vector<std::uint8_t> raw_ops;
    for (std::size_t at = 0; at < raw.size(); at += 200) {
      const std::size_t len = std::min<std::size_t>(200, raw.size() - at);
      raw_ops.push_back(0);
      raw_ops.push_back(static_cast<std::uint8_t>(len - 1));
      raw_ops.insert(raw_ops.end(), raw.begin() + static_cast<std::ptrdiff_t>(at),
                     raw.begin() + static_cast<std::ptrdiff_t>(at + len));
    }
    driver_seed("raw-transcript", 2 | 8, raw_ops);
  }

  // Signed navigation (fuzz_nav_signed.cpp): per frame 8 bytes of description
  // (flags, message, sysid, compid, link id, timestamp step lo/hi, payload
  // length) and the payload, here the payloads of the project's own frames.
  {
    std::vector<std::uint8_t> frame(512);
    auto payload = [&](std::size_t n) {  // the payload of the MAVLink 2 frame in `frame`
      if (n < 12u + frame[1]) throw std::runtime_error("fuzz-make-seeds: a frame did not encode");
      return std::vector<std::uint8_t>(frame.begin() + 10, frame.begin() + 10 + frame[1]);
    };
    slant::mavlink::Sender s(1, 1);
    const auto attitude = payload(s.encode_attitude(frame.data(), frame.size(), 1000, 0.01f, -0.02f, 1.5f));
    const auto quaternion = payload(s.encode_attitude_quaternion(frame.data(), frame.size(), 1020, {1.0f, 0.0f, 0.0f, 0.0f}));
    const auto position = payload(s.encode_local_position_ned(frame.data(), frame.size(), 1040, 1.0f, 2.0f, -3.0f, 5.0f, 0.0f, 0.0f));
    const auto heartbeat = payload(s.encode_heartbeat(frame.data(), frame.size(), slant::mavlink::Heartbeat{}));
    // Message selectors of the target: 0 ATTITUDE, 1 ATTITUDE_QUATERNION,
    // 2 LOCAL_POSITION_NED, 3 HEARTBEAT.
    auto desc = [](std::vector<std::uint8_t>& v, std::uint8_t flags, std::uint8_t message,
                   std::uint8_t link, std::uint16_t step, const std::vector<std::uint8_t>& p) {
      v.insert(v.end(), {flags, message, 1, 1, link, static_cast<std::uint8_t>(step & 0xFF),
                         static_cast<std::uint8_t>(step >> 8), static_cast<std::uint8_t>(p.size())});
      v.insert(v.end(), p.begin(), p.end());
    };
    auto nav = [&](const std::string& name, const std::vector<std::uint8_t>& v) {
      write(out / "nav_signed" / name, v.data(), v.size());
    };
    std::vector<std::uint8_t> v;
    desc(v, 1, 0, 0, 100, attitude);
    desc(v, 1, 2, 0, 100, position);
    desc(v, 1, 1, 0, 100, quaternion);
    nav("signed-stream", v);
    v.clear();
    desc(v, 0, 0, 0, 100, attitude);
    desc(v, 0, 2, 0, 100, position);
    desc(v, 1, 3, 0, 100, heartbeat);
    nav("signed-one-datagram", v);
    v.clear();
    desc(v, 1, 0, 0, 100, attitude);
    desc(v, 1, 0, 0, 0, attitude);    // the same timestamp again: a replay
    desc(v, 1 | 16, 0, 0, 50, attitude);  // older
    nav("replay", v);
    v.clear();
    desc(v, 1 | 2, 0, 0, 100, attitude);  // another key
    desc(v, 1 | 4, 0, 0, 100, attitude);  // unsigned
    desc(v, 1 | 8, 0, 0, 100, attitude);  // MAVLink 1
    desc(v, 1, 0, 0, 100, attitude);
    nav("refused-then-good", v);
    v.clear();
    for (std::uint8_t link = 0; link < 18; ++link) desc(v, 1, 3, link, 10, heartbeat);  // > 16 streams
    nav("many-streams", v);
    v.clear();
    desc(v, 1, 0, 0, 100, attitude);
    desc(v, 1 | 64, 0, 1, 30000, attitude);       // a second link, 77 s ahead
    desc(v, 1 | 16 | 64, 0, 2, 25000, attitude);  // a new stream 64 s behind it: refused
    nav("old-new-stream", v);
  }

  // .slog: a short recording with a record of every channel.
  {
    const fs::path p = out / "slog_reader" / "small.slog";
    fs::create_directories(p.parent_path());
    slant::slog::Writer w;
    auto st = w.open(p.string(), "[sensor]\nmodel = \"UTM-30LX\"\n[mount]\nkappa_deg = 12.0\n");
    n = encode_scan_reply(md, "99", 1, r.data() + 530, 20, 3, nullptr, buf.data(), buf.size());
    if (st.ok()) st = w.append(slant::slog::Channel::kScannerTx, 1, "MD0000108001000\n");
    if (st.ok()) st = w.append(slant::slog::Channel::kScannerRx, 2, buf.data(), n);
    n = v2.encode_attitude(u, buf.size(), 2000, 0.0f, 0.0f, 0.0f);
    if (st.ok()) st = w.append(slant::slog::Channel::kNavRx, 3, u, n);
    if (st.ok()) st = w.append(slant::slog::Channel::kOutTx, 4, u, n);
    if (st.ok()) st = w.append(slant::slog::Channel::kEvent, 5, "operator note");
    if (st.ok()) st = w.close();
    if (!st.ok()) throw std::runtime_error(slant::slog::describe(st, p.string()));
  }

  // Configuration: every key (the printed defaults) and a short file.
  write(out / "config" / "defaults.toml", slant::to_toml(slant::Config{}));
  write(out / "config" / "short.toml",
        "[mount]\nkappa_deg = 6.0\nupside_down = true\n[links]\nnav_udp = \"0.0.0.0:14551\"\n");
  std::printf("fuzz-make-seeds: seeds written under %s\n", out.string().c_str());
  return 0;
}
