// fuzz-make-seeds OUT_DIR: writes the seed corpora of the fuzz targets
// (fuzz/corpus/<target>/) from the project's own encoders, so the seeds are
// exactly what the sensor, the autopilot and the recorder produce. Run once
// by hand when a format changes; the files are checked in.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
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
