// A recording cut short, as by a power cut or a killed daemon: the real
// slantd --sim records, the file is then cut (truncated at random offsets, its
// last page torn, a sector inside it never written) and read back with the
// core reader. Every record that was whole before the cut must come back with
// the same content, nothing else may; and when the recording slantd is killed
// with SIGKILL, at most fsync_interval_s of the flight is missing at the end.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "run_program.hpp"
#include "slant/slog/reader.hpp"

namespace fs = std::filesystem;
using slant::slog::Reader;
using slant::slog::Record;

namespace {

const std::string kBin = std::string(SLANT_BINARY_DIR) + "/bin";
const std::string kScenario = std::string(SLANT_SOURCE_DIR) + "/scenarios/imav2010.toml";

std::int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);  // the clock slantd stamps its records with
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Work {
  fs::path dir;
  Work() {
    // One directory per test process: ctest -j runs the cases side by side.
    dir = fs::path(SLANT_BINARY_DIR) / "tests" / "power-cut-work" / std::to_string(::getpid());
    fs::create_directories(dir);
  }
};

struct Rec {
  std::uint64_t offset = 0, end = 0;  // byte range of the whole record in the file
  int channel = 0;
  std::int64_t t_ns = 0;
  std::vector<std::uint8_t> payload;
  bool operator==(const Rec& o) const {
    return channel == o.channel && t_ns == o.t_ns && payload == o.payload;
  }
};

std::vector<Rec> read_all(Reader& reader, std::vector<std::uint8_t>* damage_kinds = nullptr) {
  std::vector<Rec> out;
  Record r;
  while (reader.next(r)) {
    Rec x;
    x.offset = r.offset;
    x.end = r.offset + slant::slog::kRecordOverheadBytes + r.payload.size();
    x.channel = static_cast<int>(r.channel);
    x.t_ns = r.t_ns;
    x.payload = r.payload;
    out.push_back(std::move(x));
  }
  if (damage_kinds) {
    for (const auto& d : reader.damage()) damage_kinds->push_back(static_cast<std::uint8_t>(d.kind));
  }
  return out;
}

std::vector<std::uint8_t> file_bytes(const fs::path& p) {
  const std::string text = slant::test::read_text(p.string());
  return {text.begin(), text.end()};
}

void write_bytes(const fs::path& p, const std::uint8_t* data, std::size_t n) {
  slant::test::write_text(p.string(), std::string(reinterpret_cast<const char*>(data), n));
}

std::string config_file(const Work& w, double fsync_interval_s) {
  const fs::path p = w.dir / "record.toml";
  slant::test::write_text(p.string(), "[recording]\nfsync_interval_s = " +
                                          std::to_string(fsync_interval_s) + "\n");
  return p.string();
}

// A whole recording of slantd --sim (6 s, stopped by --duration), made once per test process.
const std::vector<std::uint8_t>& uncut_recording(std::vector<Rec>& records) {
  static std::vector<std::uint8_t> bytes;
  static std::vector<Rec> recs;
  if (bytes.empty()) {
    Work w;
    const fs::path slog = w.dir / "uncut.slog";
    fs::remove(slog);
    const auto run = slant::test::run_program(
        kBin + "/slantd", "--sim '" + kScenario + "' --duration 6 --quiet --record '" +
                              slog.string() + "' --config '" + config_file(w, 1.0) + "'",
        (w.dir / "uncut").string());
    INFO(run.err);
    REQUIRE(run.code == 0);
    bytes = file_bytes(slog);
    Reader reader;
    const auto st = reader.open(slog.string());
    INFO(st.message);
    REQUIRE(st.ok);
    recs = read_all(reader);
    REQUIRE(reader.damage().empty());
    REQUIRE(recs.size() > 300);  // scans at 40 Hz, navigation at 50+ Hz, outputs
  }
  records = recs;
  return bytes;
}

// What a reader must deliver from a file whose bytes from `cut` on are lost:
// exactly the records that ended at or before it.
std::vector<Rec> whole_before(const std::vector<Rec>& all, std::uint64_t cut) {
  std::vector<Rec> out;
  for (const Rec& r : all) {
    if (r.end <= cut) out.push_back(r);
  }
  return out;
}

void require_same(const std::vector<Rec>& got, const std::vector<Rec>& want, const char* what,
                  std::uint64_t cut) {
  INFO(what << ", cut at byte " << cut << ": " << got.size() << " records read, " << want.size()
            << " whole before the cut");
  REQUIRE(got.size() == want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    INFO("record " << i << " at byte " << want[i].offset);
    REQUIRE(got[i] == want[i]);
  }
}

std::uint64_t header_end(const std::vector<Rec>& all) { return all.front().offset; }

}  // namespace

TEST_CASE("a recording truncated at 2000 random offsets keeps every whole record") {
  std::vector<Rec> all;
  const auto& bytes = uncut_recording(all);
  std::mt19937_64 rng(20261222);
  std::uniform_int_distribution<std::uint64_t> at(header_end(all), bytes.size());
  std::size_t cuts_inside_a_record = 0;
  for (int i = 0; i < 2000; ++i) {
    const std::uint64_t cut = at(rng);
    Reader reader;
    REQUIRE(reader.open_memory(bytes.data(), cut, "cut").ok);
    std::vector<std::uint8_t> kinds;
    const auto got = read_all(reader, &kinds);
    const auto want = whole_before(all, cut);
    require_same(got, want, "truncated", cut);
    const bool mid_record = (want.empty() ? header_end(all) : want.back().end) != cut;
    cuts_inside_a_record += mid_record;
    // A cut inside a record is said once, as a truncated record; a cut between
    // records is no damage at all.
    REQUIRE(kinds.size() == (mid_record ? 1u : 0u));
    if (mid_record) REQUIRE(kinds[0] == static_cast<std::uint8_t>(slant::slog::DamageKind::kTruncated));
  }
  REQUIRE(cuts_inside_a_record > 1900);
}

TEST_CASE("a truncated recording file on disk reads like the cut in memory") {
  std::vector<Rec> all;
  const auto& bytes = uncut_recording(all);
  Work w;
  const fs::path p = w.dir / "truncated.slog";
  // Cut in the file header too: the reader refuses it with the file's name.
  for (std::uint64_t cut : {std::uint64_t{0}, std::uint64_t{10}, header_end(all) - 1}) {
    write_bytes(p, bytes.data(), cut);
    Reader reader;
    const auto st = reader.open(p.string());
    REQUIRE_FALSE(st.ok);
    REQUIRE(st.message.find(p.string()) != std::string::npos);
  }
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::uint64_t> at(header_end(all), bytes.size());
  for (int i = 0; i < 40; ++i) {
    const std::uint64_t cut = at(rng);
    write_bytes(p, bytes.data(), cut);
    REQUIRE(::truncate(p.c_str(), static_cast<off_t>(cut)) == 0);
    Reader reader;
    REQUIRE(reader.open(p.string()).ok);
    require_same(read_all(reader), whole_before(all, cut), "file truncated", cut);
  }
}

TEST_CASE("a torn last page (zeros or noise up to the 4 KiB boundary) loses only what it tore") {
  std::vector<Rec> all;
  const auto& bytes = uncut_recording(all);
  std::mt19937_64 rng(4096);
  std::uniform_int_distribution<std::uint64_t> at(header_end(all), bytes.size() - 1);
  for (int i = 0; i < 600; ++i) {
    const std::uint64_t cut = at(rng);
    const std::uint64_t page_end = (cut / 4096 + 1) * 4096;
    std::vector<std::uint8_t> torn(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut));
    const bool noise = i % 2 == 1;
    for (std::uint64_t k = cut; k < page_end; ++k) {
      torn.push_back(noise ? static_cast<std::uint8_t>(rng()) : 0);
    }
    Reader reader;
    REQUIRE(reader.open_memory(torn.data(), torn.size(), "torn").ok);
    require_same(read_all(reader), whole_before(all, cut), noise ? "noise to the page end" : "zeros to the page end", cut);
  }
}

TEST_CASE("a 512-byte sector never written inside the file loses only the records on it") {
  std::vector<Rec> all;
  const auto& bytes = uncut_recording(all);
  std::mt19937_64 rng(512);
  const std::uint64_t first_sector = (header_end(all) + 511) / 512;
  std::uniform_int_distribution<std::uint64_t> sector(first_sector, bytes.size() / 512 - 2);
  for (int i = 0; i < 300; ++i) {
    const std::uint64_t from = sector(rng) * 512, to = from + 512;
    std::vector<std::uint8_t> torn = bytes;
    std::memset(torn.data() + from, 0, 512);
    Reader reader;
    REQUIRE(reader.open_memory(torn.data(), torn.size(), "torn").ok);
    const auto got = read_all(reader);
    std::vector<Rec> want;
    for (const Rec& r : all) {
      if (r.end <= from || r.offset >= to) want.push_back(r);
    }
    require_same(got, want, "zeroed sector", from);
    REQUIRE(reader.counters().damaged_regions == 1);
  }
}

TEST_CASE("slantd --sim --record killed with SIGKILL loses at most fsync_interval_s") {
  Work w;
  // The default, and a short interval: the recorder's own hold-back must fit in it.
  const double fsync_interval_s = GENERATE(1.0, 0.25);
  const fs::path slog = w.dir / "killed.slog";
  const std::string config = config_file(w, fsync_interval_s);
  const std::string log = (w.dir / "killed.stderr").string();
  fs::remove(slog);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    const std::string slantd = kBin + "/slantd";
    ::execl(slantd.c_str(), slantd.c_str(), "--sim", kScenario.c_str(), "--quiet", "--record",
            slog.c_str(), "--config", config.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Until the recording has run for a while: the file grows once the sensor
  // has answered PP (a few seconds on a loaded machine), then 4 s more.
  const auto started = std::chrono::steady_clock::now();
  std::uintmax_t size = 0;
  while (std::chrono::steady_clock::now() - started < std::chrono::seconds(30)) {
    std::error_code ec;
    size = fs::file_size(slog, ec);
    if (!ec && size > 50'000) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  INFO(slant::test::read_text(log));
  REQUIRE(size > 50'000);
  std::this_thread::sleep_for(std::chrono::seconds(4));
  const std::int64_t killed_ns = monotonic_ns();
  REQUIRE(::kill(pid, SIGKILL) == 0);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGKILL);
  // A killed slantd leaves the emulator's pseudo-terminal directory behind
  // (the emulator itself gets SIGTERM as its parent dies): remove it.
  {
    const std::string text = slant::test::read_text(log);
    const std::size_t at = text.find("/slantd-sim-");
    if (at != std::string::npos) {
      const std::size_t begin = text.rfind(' ', at) + 1, end = text.find('/', at + 1);
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      std::error_code ec;
      fs::remove_all(text.substr(begin, end - begin), ec);
    }
  }

  Reader reader;
  const auto st = reader.open(slog.string());
  INFO(st.message);
  REQUIRE(st.ok);
  std::vector<std::uint8_t> kinds;
  const auto recs = read_all(reader, &kinds);
  // Records go to the kernel whole (one write each): the page cache keeps
  // them when the process dies, so nothing in the file is damaged.
  REQUIRE(kinds.empty());
  REQUIRE(recs.size() > 300);
  std::int64_t last_ns = 0;
  std::int64_t last_per_channel[8] = {};
  for (const Rec& r : recs) {
    last_ns = std::max(last_ns, r.t_ns);
    if (r.channel >= 1 && r.channel <= 5) {
      REQUIRE(r.t_ns >= last_per_channel[r.channel]);  // time order per channel (slog.md)
      last_per_channel[r.channel] = r.t_ns;
    }
  }
  const double lost_s = static_cast<double>(killed_ns - last_ns) * 1e-9;
  std::printf("fsync_interval_s %.2f: newest record %.3f s before the SIGKILL, %zu records\n",
              fsync_interval_s, lost_s, recs.size());
  INFO("newest record " << lost_s << " s before the SIGKILL");
  REQUIRE(last_ns <= killed_ns);
  REQUIRE(lost_s <= fsync_interval_s);
  // The scanner and the navigation were both still being recorded at the end.
  REQUIRE(static_cast<double>(killed_ns - last_per_channel[1]) * 1e-9 <= fsync_interval_s);
  REQUIRE(static_cast<double>(killed_ns - last_per_channel[3]) * 1e-9 <= fsync_interval_s);
}
