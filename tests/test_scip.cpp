// SCIP 2.0 codec: spec vectors, encoder layout, the stream parser under splits,
// junk, mid-stream joins, corruption, error replies.
#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <random>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "slant/hokuyo/encoder.hpp"
#include "slant/hokuyo/encoding.hpp"
#include "slant/hokuyo/parser.hpp"
#include "slant/hokuyo/sensor_info.hpp"

// Counts heap allocations so a test can show the parser makes none per scan.
#include "counting_new.hpp"

using namespace slant;
using namespace slant::hokuyo;

namespace {

struct ReplyCopy {
  ScipCommand command;
  std::string echo, tag, status;
  int remaining_scans;
  std::vector<std::string> payloads, keys, values;
  std::vector<bool> sum_ok;
};

// Keeps copies of everything the parser reports.
class Collector : public ScipListener {
 public:
  std::vector<Scan> scans;
  std::vector<ScipReplyInfo> scan_infos;  // echo views are not kept valid
  std::vector<int> scan_remaining;
  std::vector<std::string> scan_echoes;
  std::vector<ReplyCopy> replies;
  std::vector<ScipError> errors;
  bool keep_scans = true;
  long scans_seen = 0;

  void on_scan(const Scan& scan, const ScipReplyInfo& info) override {
    ++scans_seen;
    if (!keep_scans) return;
    scans.push_back(scan);
    scan_remaining.push_back(info.remaining_scans);
    scan_echoes.emplace_back(info.echo);
  }
  void on_reply(const ScipReplyInfo& info, const ScipReplyLines& lines) override {
    ReplyCopy r{info.command, std::string(info.echo), std::string(info.tag),
                std::string(info.status), info.remaining_scans, {}, {}, {}, {}};
    for (const ScipLine& l : lines) {
      r.payloads.emplace_back(l.payload);
      r.keys.emplace_back(l.key);
      r.values.emplace_back(l.value);
      r.sum_ok.push_back(l.sum_ok);
    }
    replies.push_back(r);
  }
  void on_error(const ScipError& e) override { errors.push_back(e); }

  long count_errors(ScipErrorReason r) const {
    return std::count_if(errors.begin(), errors.end(),
                         [r](const ScipError& e) { return e.reason == r; });
  }
};

struct TestScan {
  std::uint32_t time_ms = 0;
  std::vector<std::uint32_t> ranges;
  std::vector<std::uint32_t> intensities;
};

TestScan random_scan(std::mt19937& rng, int count = kMaxSteps, bool intensity = false) {
  TestScan s;
  s.time_ms = std::uniform_int_distribution<std::uint32_t>(0, 0xFFFFFF)(rng);
  std::uniform_int_distribution<std::uint32_t> range(23, 30000), code(1, 5), pick(0, 9);
  for (int i = 0; i < count; ++i) {
    s.ranges.push_back(pick(rng) == 0 ? code(rng) : range(rng));
    if (intensity) s.intensities.push_back(range(rng));
  }
  return s;
}

std::string encode_scan(std::string_view echo, const TestScan& s, int cpv = 3,
                        std::string_view status = "99") {
  std::string out(scan_reply_size(echo.size(), static_cast<int>(s.ranges.size()), cpv,
                                  !s.intensities.empty()),
                  '\0');
  const std::size_t n = encode_scan_reply(echo, status, s.time_ms, s.ranges.data(),
                                          static_cast<int>(s.ranges.size()), cpv,
                                          s.intensities.empty() ? nullptr : s.intensities.data(),
                                          out.data(), out.size());
  REQUIRE(n == out.size());
  return out;
}

std::string encode_plain(std::string_view echo, std::string_view status,
                         std::vector<std::string_view> lines = {}) {
  char buf[4096];
  const std::size_t n = encode_reply(echo, status, lines.data(), static_cast<int>(lines.size()),
                                     buf, sizeof buf);
  REQUIRE(n > 0);
  return std::string(buf, n);
}

bool same_scan(const Scan& got, const TestScan& want) {
  if (got.count != static_cast<int>(want.ranges.size()) || got.sensor_time_ms != want.time_ms) {
    return false;
  }
  for (int i = 0; i < got.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (got.range_mm[k] != want.ranges[k]) return false;
    if (!want.intensities.empty() && got.intensity[k] != want.intensities[k]) return false;
  }
  return got.has_intensity == !want.intensities.empty();
}

constexpr std::string_view kMdFull = "MD0000108001000";

void check_bytes_accounted(const ScipParser& p) {
  const ScipCounters& c = p.counters();
  CHECK(c.bytes_delivered + c.bytes_skipped == c.bytes_total);
}

}  // namespace

TEST_CASE("encoding: spec vectors for 2-, 3- and 4-char values") {
  std::uint32_t v = 0;
  REQUIRE(decode_chars("CB", 2, v));
  CHECK(v == 1234);
  REQUIRE(decode_chars("1Dh", 3, v));
  CHECK(v == 5432);
  REQUIRE(decode_chars("m2@0", 4, v));
  CHECK(v == 16000000);
  char out[4];
  encode_chars(1234, 2, out);
  CHECK(std::string(out, 2) == "CB");
  encode_chars(5432, 3, out);
  CHECK(std::string(out, 3) == "1Dh");
  encode_chars(16000000, 4, out);
  CHECK(std::string(out, 4) == "m2@0");
  // Out-of-range chars are refused, too-large values clamped.
  CHECK_FALSE(decode_chars("p0", 2, v));
  CHECK_FALSE(decode_chars("0\n", 2, v));
  encode_chars(5000, 2, out);
  REQUIRE(decode_chars(out, 2, v));
  CHECK(v == 4095);
}

TEST_CASE("encoding: spec sum chars") {
  CHECK(sum_char("00") == 'P');
  CHECK(sum_char("99") == 'b');
  CHECK(sum_char("0E") == 'e');
  CHECK(sum_char("Hokuyo") == 'o');
}

TEST_CASE("encoder: the real -EW PP reply byte for byte, and read back") {
  SensorParameters ew;
  ew.model = "UTM-30LX-EW";
  ew.dmax_mm = 60000;
  char buf[512];
  const std::size_t n = encode_pp_reply("PP", ew, buf, sizeof buf);
  const std::string want =
      "PP\n00P\nMODL:UTM-30LX-EW;I\nDMIN:23;7\nDMAX:60000;J\nARES:1440;^\nAMIN:0;?\n"
      "AMAX:1080;Z\nAFRT:540;0\nSCAN:2400;U\n\n";
  REQUIRE(std::string(buf, n) == want);

  Collector c;
  ScipParser p(c);
  p.feed(want);
  REQUIRE(c.replies.size() == 1);
  CHECK(c.replies[0].command == ScipCommand::kPP);
  CHECK(c.replies[0].status == "00");
  CHECK(c.replies[0].keys.size() == 8);
  CHECK(p.counters().info_sum_warnings == 0);
}

TEST_CASE("sensor parameters: taken from a PP reply, bad ones named") {
  struct PpCatcher : ScipListener {
    SensorParameters params;
    InfoParseResult result{false, {}, {}};
    void on_scan(const Scan&, const ScipReplyInfo&) override {}
    void on_reply(const ScipReplyInfo&, const ScipReplyLines& lines) override {
      result = parse_sensor_parameters(lines, params);
    }
    void on_error(const ScipError&) override {}
  };
  {
    PpCatcher c;
    ScipParser p(c);
    p.feed(
        "PP\n00P\nMODL:UTM-30LX-EW;I\nDMIN:23;7\nDMAX:60000;J\nARES:1440;^\nAMIN:0;?\n"
        "AMAX:1080;Z\nAFRT:540;0\nSCAN:2400;U\n\n");
    REQUIRE(c.result.ok);
    CHECK(c.params.model == "UTM-30LX-EW");
    CHECK(c.params.dmin_mm == 23);
    CHECK(c.params.dmax_mm == 60000);
    CHECK(c.params.ares == 1440);
    CHECK(c.params.amin == 0);
    CHECK(c.params.amax == 1080);
    CHECK(c.params.afrt == 540);
    CHECK(c.params.scan_rpm == 2400);
    CHECK(c.params.scan_period_ns() == 25'000'000);
    CHECK(c.params.step_period_ns() == 17361);
  }
  {
    PpCatcher c;
    ScipParser p(c);
    p.feed(encode_plain("PP", "00", {"MODL:X", "DMIN:23", "DMAX:30000", "ARES:1440", "AMIN:0",
                                     "AMAX:1080", "SCAN:2400"}));
    CHECK_FALSE(c.result.ok);
    CHECK(c.result.key == "AFRT");
    CHECK(c.result.why == "missing");
  }
  {
    PpCatcher c;
    ScipParser p(c);
    p.feed(encode_plain("PP", "00", {"MODL:X", "DMIN:23", "DMAX:30000", "ARES:1440", "AMIN:0",
                                     "AMAX:10x0", "AFRT:540", "SCAN:2400"}));
    CHECK_FALSE(c.result.ok);
    CHECK(c.result.key == "AMAX");
    CHECK(c.result.why == "not an integer");
  }
  {
    PpCatcher c;
    ScipParser p(c);
    p.feed(encode_plain("PP", "00", {"MODL:X", "DMIN:23", "DMAX:30000", "ARES:1440", "AMIN:0",
                                     "AMAX:1080", "AFRT:1200", "SCAN:2400"}));
    CHECK_FALSE(c.result.ok);
    CHECK(c.result.key == "AFRT");
  }
}

TEST_CASE("encoder: full MD scan layout (50 blocks of 64 + one of 43)") {
  std::mt19937 rng(1);
  const TestScan s = random_scan(rng);
  const std::string bytes = encode_scan(kMdFull, s);
  CHECK(bytes.size() == 16 + 4 + 6 + 3243 + 2 * 51 + 1);
  CHECK(bytes.compare(0, 20, "MD0000108001000\n99b\n") == 0);
  char t[4];
  encode_chars(s.time_ms, 4, t);
  CHECK(bytes.substr(20, 6) == std::string(t, 4) + sum_char(std::string_view(t, 4)) + "\n");
  std::size_t pos = 26;
  for (int block = 0; block < 51; ++block) {
    const std::size_t lf = bytes.find('\n', pos);
    const std::size_t len = lf - pos;
    CHECK(len == (block < 50 ? 65u : 44u));
    CHECK(bytes[lf - 1] == sum_char(std::string_view(bytes).substr(pos, len - 1)));
    pos = lf + 1;
  }
  CHECK(bytes.substr(pos) == "\n");
  // First value is the first range.
  std::uint32_t v = 0;
  REQUIRE(decode_chars(bytes.data() + 26, 3, v));
  CHECK(v == s.ranges[0]);
  // A buffer one byte short is refused.
  std::vector<char> small(bytes.size() - 1);
  CHECK(encode_scan_reply(kMdFull, "99", s.time_ms, s.ranges.data(), kMaxSteps, 3, nullptr,
                          small.data(), small.size()) == 0);
}

TEST_CASE("parser: round trip of a full 1081-step MD scan") {
  std::mt19937 rng(2);
  const TestScan s = random_scan(rng);
  Collector c;
  ScipParser p(c);
  p.feed(encode_plain(kMdFull, "00"));  // acknowledge
  p.feed(encode_scan(kMdFull, s));
  REQUIRE(c.replies.size() == 1);
  CHECK(c.replies[0].command == ScipCommand::kMD);
  CHECK(c.replies[0].status == "00");
  REQUIRE(c.scans.size() == 1);
  const Scan& got = c.scans[0];
  CHECK(same_scan(got, s));
  CHECK(got.first_step == 0);
  CHECK(got.last_step == 1080);
  CHECK(got.cluster == 1);
  CHECK(got.count == 1081);
  CHECK(got.t_step0_ns == 0);
  CHECK_FALSE(got.has_intensity);
  CHECK(c.scan_remaining[0] == 0);
  CHECK(c.errors.empty());
  CHECK(p.counters().scans_ok == 1);
  CHECK(p.counters().bytes_skipped == 0);
  CHECK(p.idle());
  check_bytes_accounted(p);
}

TEST_CASE("parser: byte by byte and random splits give the same scans") {
  std::mt19937 rng(3);
  std::vector<TestScan> want;
  std::string stream = encode_plain(kMdFull, "00");
  for (int i = 0; i < 20; ++i) {
    want.push_back(random_scan(rng));
    stream += encode_scan(kMdFull, want.back());
  }
  {
    Collector c;
    ScipParser p(c);
    for (char ch : stream) p.feed(&ch, 1);
    REQUIRE(c.scans.size() == want.size());
    for (std::size_t i = 0; i < want.size(); ++i) CHECK(same_scan(c.scans[i], want[i]));
    CHECK(c.errors.empty());
  }
  for (int trial = 0; trial < 20; ++trial) {
    Collector c;
    ScipParser p(c);
    std::size_t pos = 0;
    std::uniform_int_distribution<std::size_t> len(0, 5000);
    while (pos < stream.size()) {
      const std::size_t n = std::min(len(rng), stream.size() - pos);
      p.feed(stream.data() + pos, n);
      pos += n;
    }
    REQUIRE(c.scans.size() == want.size());
    for (std::size_t i = 0; i < want.size(); ++i) CHECK(same_scan(c.scans[i], want[i]));
    CHECK(c.errors.empty());
    check_bytes_accounted(p);
  }
}

TEST_CASE("parser: junk before and between scans is skipped and counted") {
  std::mt19937 rng(4);
  const TestScan a = random_scan(rng), b = random_scan(rng);
  const std::string junk1 = "garbage\n\n#$%\n";                 // 13 bytes of lines
  const std::string junk2 = std::string("\x01\xff\x80zz", 5);   // no LF: ends at the echo
  const std::string stream = junk1 + encode_scan(kMdFull, a) + junk2 + encode_scan(kMdFull, b);
  Collector c;
  ScipParser p(c);
  p.feed(stream);
  REQUIRE(c.scans.size() == 2);
  CHECK(same_scan(c.scans[0], a));
  CHECK(same_scan(c.scans[1], b));
  CHECK(p.counters().bytes_skipped == junk1.size() + junk2.size());
  CHECK(p.counters().resyncs == 2);
  REQUIRE(c.count_errors(ScipErrorReason::kJunkSkipped) == 2);
  CHECK(c.errors[0].offset == 0);
  CHECK(c.errors[0].length == junk1.size());
  CHECK(c.errors[1].length == junk2.size());
  CHECK(c.errors[1].offset == junk1.size() + encode_scan(kMdFull, a).size());
  CHECK(p.counters().scans_rejected == 0);
  check_bytes_accounted(p);
}

TEST_CASE("parser: a long run of binary junk without LF, then a scan") {
  std::mt19937 rng(5);
  std::string junk(5000, '\0');
  std::uniform_int_distribution<int> byte(0, 255);
  for (char& ch : junk) {
    ch = static_cast<char>(byte(rng));
    if (ch == '\n') ch = 'x';
  }
  const TestScan a = random_scan(rng);
  Collector c;
  ScipParser p(c);
  p.feed(junk + encode_scan(kMdFull, a));
  REQUIRE(c.scans.size() == 1);
  CHECK(same_scan(c.scans[0], a));
  CHECK(p.counters().bytes_skipped == junk.size());
  CHECK(p.counters().resyncs == 1);
  check_bytes_accounted(p);
}

TEST_CASE("parser: a stream joined in the middle of a scan drops it and decodes the next") {
  std::mt19937 rng(6);
  const TestScan a = random_scan(rng), b = random_scan(rng), d = random_scan(rng);
  const std::string sa = encode_scan(kMdFull, a);
  const std::string rest = encode_scan(kMdFull, b) + encode_scan(kMdFull, d);
  // Join at many places inside the first scan, including inside its echo.
  for (std::size_t cut = 1; cut < sa.size(); cut += 37) {
    Collector c;
    ScipParser p(c);
    p.feed(sa.substr(cut) + rest);
    REQUIRE(c.scans.size() == 2);
    CHECK(same_scan(c.scans[0], b));
    CHECK(same_scan(c.scans[1], d));
    CHECK(p.counters().bytes_skipped == sa.size() - cut);
    CHECK(p.counters().resyncs == 1);
    CHECK(p.counters().scans_rejected == 0);
    check_bytes_accounted(p);
  }
}

TEST_CASE("parser: a scan cut short is rejected, the next one decoded") {
  std::mt19937 rng(7);
  const TestScan a = random_scan(rng), b = random_scan(rng);
  const std::string sa = encode_scan(kMdFull, a);
  for (std::size_t keep : {std::size_t{10}, std::size_t{30}, std::size_t{700}, sa.size() - 5,
                           sa.size() - 1}) {
    Collector c;
    ScipParser p(c);
    p.feed(sa.substr(0, keep) + encode_scan(kMdFull, b));
    REQUIRE(c.scans.size() == 1);
    CHECK(same_scan(c.scans[0], b));
    CHECK(p.counters().scans_rejected + p.counters().resyncs >= 1);
    check_bytes_accounted(p);
  }
  // Cut after a whole data line: the next echo arrives where data should be.
  {
    Collector c;
    ScipParser p(c);
    const std::size_t after_line = 26 + 66 * 10;  // ten whole data lines
    p.feed(sa.substr(0, after_line) + encode_scan(kMdFull, b));
    REQUIRE(c.scans.size() == 1);
    CHECK(same_scan(c.scans[0], b));
    CHECK(p.counters().scans_rejected == 1);
    CHECK(p.counters().rejected(ScipErrorReason::kTruncated) == 1);
    check_bytes_accounted(p);
  }
}

TEST_CASE("parser: corrupted streams - zero corrupted scans accepted, every loss counted") {
  // 1000 scans, each with one random byte replaced by another value, interleaved
  // with intact scans that must all come through.
  std::mt19937 rng(8);
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<TestScan> want;
  std::vector<bool> corrupted;
  std::string stream;
  for (int i = 0; i < 1000; ++i) {
    for (int k = 0; k < 2; ++k) {
      want.push_back(random_scan(rng));
      std::string s = encode_scan(kMdFull, want.back());
      if (k == 0) {
        const std::size_t at = std::uniform_int_distribution<std::size_t>(0, s.size() - 1)(rng);
        char repl;
        do {
          repl = static_cast<char>(byte(rng));
        } while (repl == s[at]);
        s[at] = repl;
      }
      corrupted.push_back(k == 0);
      stream += s;
    }
  }
  want.push_back(random_scan(rng));
  corrupted.push_back(false);
  stream += encode_scan(kMdFull, want.back());

  Collector c;
  ScipParser p(c);
  p.feed(stream);
  // Match accepted scans to the originals in order (timestamps are random).
  std::size_t next = 0;
  long intact_ok = 0, corrupted_ok = 0;
  for (const Scan& got : c.scans) {
    while (next < want.size() && want[next].time_ms != got.sensor_time_ms) ++next;
    REQUIRE(next < want.size());
    CHECK(same_scan(got, want[next]));  // an accepted scan equals its original
    (corrupted[next] ? corrupted_ok : intact_ok)++;
    ++next;
  }
  CHECK(intact_ok == 1001);  // nothing intact is lost
  const ScipCounters& k = p.counters();
  // Every corrupted scan is either accepted intact (damage in fields that do not
  // change the scan, e.g. the echo's nn), rejected and counted, or lost as junk
  // and counted as one resync.
  CHECK(static_cast<long>(k.scans_ok) == intact_ok + corrupted_ok);
  CHECK(k.scans_ok + k.scans_rejected + k.resyncs == 2001);
  CHECK(k.scans_rejected > 900);
  std::uint64_t by_reason = 0;
  for (std::uint64_t n : k.scans_rejected_by_reason) by_reason += n;
  CHECK(by_reason == k.scans_rejected);
  CHECK(k.rejected(ScipErrorReason::kBadSum) > 0);
  CHECK(k.rejected(ScipErrorReason::kBadLength) > 0);
  check_bytes_accounted(p);
}

TEST_CASE("parser: ME scans carry interleaved intensities") {
  std::mt19937 rng(9);
  const TestScan s = random_scan(rng, kMaxSteps, true);
  const std::string bytes = encode_scan("ME0000108001000", s);
  CHECK(bytes.size() == scan_reply_size(15, kMaxSteps, 3, true));
  // Interleaved: range 0 then intensity 0.
  std::uint32_t v = 0;
  REQUIRE(decode_chars(bytes.data() + 26 + 3, 3, v));
  CHECK(v == s.intensities[0]);
  Collector c;
  ScipParser p(c);
  p.feed(bytes);
  REQUIRE(c.scans.size() == 1);
  CHECK(c.scans[0].has_intensity);
  CHECK(same_scan(c.scans[0], s));
}

TEST_CASE("parser: GD single scan, MS and GS 2-char scans, clusters") {
  std::mt19937 rng(10);
  {
    const TestScan s = random_scan(rng, 101);
    Collector c;
    ScipParser p(c);
    p.feed(encode_scan("GD0440054001", s, 3, "00"));
    REQUIRE(c.scans.size() == 1);
    CHECK(same_scan(c.scans[0], s));
    CHECK(c.scans[0].first_step == 440);
    CHECK(c.scans[0].last_step == 540);
    CHECK(c.scans[0].step_of(100) == 540);
  }
  {
    TestScan s = random_scan(rng, 541);
    for (auto& r : s.ranges) r = std::min<std::uint32_t>(r, 4095);
    Collector c;
    ScipParser p(c);
    p.feed(encode_scan("MS0000108002000", s, 2));  // cluster 2: 541 values
    p.feed(encode_scan("GS0000108002", s, 2, "00"));
    REQUIRE(c.scans.size() == 2);
    CHECK(same_scan(c.scans[0], s));
    CHECK(same_scan(c.scans[1], s));
    CHECK(c.scans[0].cluster == 2);
    CHECK(c.scans[0].step_of(1) == 2);
  }
  {
    // Cluster 00 is read as 1.
    const TestScan s = random_scan(rng);
    Collector c;
    ScipParser p(c);
    p.feed(encode_scan("MD0000108000000", s));
    REQUIRE(c.scans.size() == 1);
    CHECK(c.scans[0].cluster == 1);
    CHECK(same_scan(c.scans[0], s));
  }
}

TEST_CASE("parser: error statuses are replies with their code") {
  Collector c;
  ScipParser p(c);
  p.feed(encode_plain("MD0000108101000", "04"));  // end step out of range
  p.feed(encode_plain("QT", "0E"));               // left in time-adjust mode
  p.feed(encode_plain("BM", "02"));               // already on
  p.feed(encode_plain("GD0000108001", "10"));     // laser off
  p.feed(encode_plain("MD00001080", "0C"));       // too few parameters, echoed as sent
  p.feed(encode_plain("XY", "0E"));               // undefined command
  p.feed(encode_plain("TM3", "01"));              // bad code
  REQUIRE(c.replies.size() == 7);
  CHECK(c.replies[0].command == ScipCommand::kMD);
  CHECK(c.replies[0].status == "04");
  CHECK(c.replies[1].command == ScipCommand::kQT);
  CHECK(c.replies[1].status == "0E");
  CHECK(c.replies[2].status == "02");
  CHECK(c.replies[3].command == ScipCommand::kGD);
  CHECK(c.replies[3].status == "10");
  CHECK(c.replies[4].command == ScipCommand::kMD);
  CHECK(c.replies[4].status == "0C");
  CHECK(c.replies[5].command == ScipCommand::kUnknown);
  CHECK(c.replies[5].echo == "XY");
  CHECK(c.replies[6].command == ScipCommand::kTM);
  CHECK(p.counters().error_replies == 7);
  CHECK(p.counters().replies_ok == 0);
  CHECK(c.scans.empty());
  CHECK(c.errors.empty());
  check_bytes_accounted(p);
}

TEST_CASE("parser: a finite MD request counts down nn, infinite stays 00, tags kept") {
  std::mt19937 rng(11);
  const std::string request = "MD0000108001003;scan7";
  Collector c;
  ScipParser p(c);
  p.feed(encode_plain(request, "00"));
  std::vector<TestScan> want;
  char echo[64];
  for (int remaining = 2; remaining >= 0; --remaining) {
    want.push_back(random_scan(rng));
    p.feed(encode_scan(scan_echo(request, remaining, echo, sizeof echo), want.back()));
  }
  REQUIRE(c.replies.size() == 1);
  CHECK(c.replies[0].remaining_scans == 3);
  CHECK(c.replies[0].tag == "scan7");
  REQUIRE(c.scans.size() == 3);
  CHECK(c.scan_remaining == std::vector<int>{2, 1, 0});
  CHECK(c.scan_echoes[0] == "MD0000108001002;scan7");
  for (int i = 0; i < 3; ++i) CHECK(same_scan(c.scans[i], want[i]));
}

TEST_CASE("parser: info lines with a wrong sum are kept with a warning, scan lines are not") {
  std::mt19937 rng(12);
  Collector c;
  ScipParser p(c);
  // VV with the FIRM sum off by one, and a value holding ';' and ':'.
  std::string vv = encode_plain("VV", "00",
                                {"VEND:Hokuyo Automatic Co.,Ltd.", "PROD:SOKUIKI;Sensor", "FIRM:1.1",
                                 "PROT:SCIP 2.0", "SERI:H1:2"});
  const std::size_t firm = vv.find("FIRM:1.1;") + 9;
  vv[firm] = static_cast<char>(vv[firm] + 1);
  p.feed(vv);
  REQUIRE(c.replies.size() == 1);
  CHECK(c.replies[0].values ==
        std::vector<std::string>{"Hokuyo Automatic Co.,Ltd.", "SOKUIKI;Sensor", "1.1", "SCIP 2.0",
                                 "H1:2"});
  CHECK(c.replies[0].sum_ok == std::vector<bool>{true, true, false, true, true});
  CHECK(p.counters().info_sum_warnings == 1);
  REQUIRE(c.count_errors(ScipErrorReason::kInfoSum) == 1);
  CHECK_FALSE(c.errors[0].rejected);

  // The same off-by-one on one scan data line rejects the scan.
  const TestScan s = random_scan(rng);
  std::string bytes = encode_scan(kMdFull, s);
  const std::size_t sum_at = 26 + 66 * 3 + 64;  // sum char of the fourth block
  bytes[sum_at] = static_cast<char>(bytes[sum_at] == 'o' ? 'n' : bytes[sum_at] + 1);
  p.feed(bytes);
  CHECK(c.scans.empty());
  CHECK(p.counters().scans_rejected == 1);
  CHECK(p.counters().rejected(ScipErrorReason::kBadSum) == 1);
  const ScipError& e = c.errors.back();
  CHECK(e.reason == ScipErrorReason::kBadSum);
  CHECK(e.rejected);
  CHECK(e.command == ScipCommand::kMD);
  CHECK(e.offset == vv.size() + 26 + 66 * 3);
  CHECK(e.line_index == 4);  // timestamp is line 0
  // Intact scans after it are fine.
  p.feed(encode_scan(kMdFull, s));
  REQUIRE(c.scans.size() == 1);
  CHECK(same_scan(c.scans[0], s));
  check_bytes_accounted(p);
}

TEST_CASE("parser: TM1, VV and II replies round trip through the encoders") {
  Collector c;
  ScipParser p(c);
  char buf[1024];
  p.feed(buf, encode_tm1_reply("TM1", 0x123456, buf, sizeof buf));
  p.feed(buf, encode_vv_reply("VV", VersionInfo{}, buf, sizeof buf));
  SensorState st;
  st.laser_on = true;
  st.time_ms = 0xABCDE;
  p.feed(buf, encode_ii_reply("II;t1", st, buf, sizeof buf));
  REQUIRE(c.replies.size() == 3);
  CHECK(c.replies[0].command == ScipCommand::kTM);
  REQUIRE(c.replies[0].payloads.size() == 1);
  std::uint32_t t = 0;
  REQUIRE(decode_chars(c.replies[0].payloads[0].data(), 4, t));
  CHECK(t == 0x123456);
  CHECK(c.replies[1].keys == std::vector<std::string>{"VEND", "PROD", "FIRM", "PROT", "SERI"});
  CHECK(c.replies[1].values[3] == "SCIP 2.0");
  CHECK(c.replies[2].tag == "t1");
  CHECK(c.replies[2].values[1] == "ON");
  CHECK(c.replies[2].values[2] == "Initial(2400[rpm])");
  CHECK(c.replies[2].values[5] == "0ABCDE");
  CHECK(p.counters().info_sum_warnings == 0);
  CHECK(c.errors.empty());
}

TEST_CASE("parser: a TM1 time line with a wrong sum rejects the reply") {
  struct TimeCatcher : ScipListener {
    int replies = 0;
    std::uint32_t t = 0;
    bool ok = false;
    void on_scan(const Scan&, const ScipReplyInfo&) override {}
    void on_reply(const ScipReplyInfo&, const ScipReplyLines& lines) override {
      ++replies;
      ok = parse_tm1_time(lines, t);
    }
    void on_error(const ScipError&) override {}
  } c;
  ScipParser p(c);
  char buf[64];
  std::string good(buf, encode_tm1_reply("TM1", 777, buf, sizeof buf));
  std::string bad = good;
  bad[good.size() - 3] = static_cast<char>(bad[good.size() - 3] ^ 1);  // the sum char
  p.feed(bad);
  CHECK(c.replies == 0);
  CHECK(p.counters().replies_rejected == 1);
  p.feed(good);
  CHECK(c.replies == 1);
  CHECK(c.ok);
  CHECK(c.t == 777);
}

TEST_CASE("parser: a line longer than any reply line rejects the reply") {
  std::mt19937 rng(13);
  const TestScan s = random_scan(rng);
  std::string bytes = encode_scan(kMdFull, s);
  // Remove the LFs of three data lines: a 196-char line.
  std::size_t at = 26;
  for (int k = 0; k < 3; ++k) {
    at = bytes.find('\n', at);
    bytes.erase(at, 1);
  }
  Collector c;
  ScipParser p(c);
  p.feed(bytes + encode_scan(kMdFull, s));
  REQUIRE(c.scans.size() == 1);
  CHECK(same_scan(c.scans[0], s));
  CHECK(p.counters().rejected(ScipErrorReason::kLineTooLong) == 1);
  CHECK(c.count_errors(ScipErrorReason::kLineTooLong) == 1);
  check_bytes_accounted(p);
}

TEST_CASE("parser: echo with impossible parameters and a 99 status is rejected") {
  std::mt19937 rng(14);
  const TestScan s = random_scan(rng);
  Collector c;
  ScipParser p(c);
  // Start after end: a real sensor answers 05, never 99.
  p.feed(encode_scan("MD1080000001000", s));
  CHECK(c.scans.empty());
  CHECK(p.counters().rejected(ScipErrorReason::kBadEcho) == 1);
  // 99 on a GD is impossible too.
  p.feed(encode_scan("GD0000108001", s));
  CHECK(p.counters().rejected(ScipErrorReason::kBadEcho) == 2);
  p.feed(encode_scan(kMdFull, s));
  CHECK(c.scans.size() == 1);
  check_bytes_accounted(p);
}

TEST_CASE("parser: a damaged reply end does not take the next scan with it") {
  std::mt19937 rng(15);
  const TestScan a = random_scan(rng), b = random_scan(rng);
  std::string sa = encode_scan(kMdFull, a);
  sa.back() = 'X';  // the final empty line's LF: 'X' now prefixes the next echo
  Collector c;
  ScipParser p(c);
  p.feed(sa + encode_scan(kMdFull, b));
  REQUIRE(c.scans.size() == 1);
  CHECK(same_scan(c.scans[0], b));
  CHECK(p.counters().scans_rejected == 1);
  check_bytes_accounted(p);
}

TEST_CASE("parser: reset drops a partial reply and counts its bytes") {
  std::mt19937 rng(16);
  const TestScan a = random_scan(rng);
  const std::string sa = encode_scan(kMdFull, a);
  Collector c;
  ScipParser p(c);
  p.feed(sa.substr(0, 1000));
  CHECK_FALSE(p.idle());
  p.reset();
  CHECK(p.idle());
  p.feed(sa);
  REQUIRE(c.scans.size() == 1);
  CHECK(p.counters().bytes_skipped == 1000);
  check_bytes_accounted(p);
}

TEST_CASE("parser: no heap allocation per scan once constructed") {
  struct Counting : ScipListener {
    long scans = 0, replies = 0, errors = 0;
    void on_scan(const Scan&, const ScipReplyInfo&) override { ++scans; }
    void on_reply(const ScipReplyInfo&, const ScipReplyLines&) override { ++replies; }
    void on_error(const ScipError&) override { ++errors; }
  } c;
  std::mt19937 rng(17);
  std::string stream;
  for (int i = 0; i < 50; ++i) stream += encode_scan(kMdFull, random_scan(rng));
  stream += "junk\n" + encode_plain("VV", "00", {"VEND:x", "PROD:y"});
  std::string broken = encode_scan(kMdFull, random_scan(rng));
  broken[500] = '!';
  stream += broken;
  stream += std::string(500, 'z');  // a line too long
  stream += encode_scan("ME0000108001000", random_scan(rng, kMaxSteps, true));
  auto parser = std::make_unique<ScipParser>(c);
  const std::size_t before = g_allocations.load();
  for (int round = 0; round < 3; ++round) {
    for (std::size_t pos = 0; pos < stream.size(); pos += 777) {
      parser->feed(stream.data() + pos, std::min<std::size_t>(777, stream.size() - pos));
    }
  }
  CHECK(g_allocations.load() - before == 0);
  CHECK(c.scans == 153);
  CHECK(c.replies == 3);
  CHECK(parser->counters().scans_rejected == 3);
}

TEST_CASE("scan decode: every 2- and 3-char value decodes as decode_chars does, on every path") {
  // All 64^3 three-char values in one buffer, decoded contiguously (MD/GD) and
  // every second one (ME's ranges): the same values as the char-by-char rule.
  std::vector<char> chars(3u * 262144u + kDecodePadding, '0');
  for (std::uint32_t v = 0; v < 262144u; ++v) encode_chars(v, 3, chars.data() + 3 * v);
  std::vector<std::uint32_t> out(262144u, 0xFFFFFFFFu);
  decode_values(chars.data(), 262144, 3, 3, out.data());
  bool all = true;
  for (std::uint32_t v = 0; v < 262144u; ++v) all = all && out[v] == v;
  CHECK(all);
  std::fill(out.begin(), out.end(), 0xFFFFFFFFu);
  decode_values(chars.data(), 131072, 3, 6, out.data());
  all = true;
  for (std::uint32_t k = 0; k < 131072u; ++k) all = all && out[k] == 2 * k && out[131072u + k] == 0xFFFFFFFFu;
  CHECK(all);
  // Counts that leave a tail after the 4-at-a-time part, at odd offsets.
  for (int count = 0; count < 11; ++count) {
    std::vector<std::uint32_t> few(16, 7u);
    decode_values(chars.data() + 3 * 1000, count, 3, 3, few.data());
    for (int i = 0; i < count; ++i) CHECK(few[static_cast<std::size_t>(i)] == 1000u + static_cast<std::uint32_t>(i));
    CHECK(few[static_cast<std::size_t>(count)] == 7u);
  }
  std::vector<char> two(2u * 4096u + kDecodePadding, '0');
  for (std::uint32_t v = 0; v < 4096u; ++v) encode_chars(v, 2, two.data() + 2 * v);
  std::vector<std::uint32_t> out2(4096u + 1, 0xFFFFFFFFu);
  decode_values(two.data(), 4093, 2, 2, out2.data());  // not a multiple of 8
  all = true;
  for (std::uint32_t v = 0; v < 4093u; ++v) all = all && out2[v] == v;
  CHECK(all);
  CHECK(out2[4093] == 0xFFFFFFFFu);
  INFO("decode path: " << decode_path());
  CHECK((std::string(decode_path()) == "ssse3" || std::string(decode_path()) == "scalar"));
}

TEST_CASE("scan decode: a data line's verdict is the sum rule first, then the char rule, for every damage") {
  // Every length up to a full block, every position, every byte value put in:
  // the verdict is what sum_char and is_encoded_char say, in that order.
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> enc(0x30, 0x6F);
  char line[kScanBlockChars + 1];
  char copy[kScanBlockChars + 16];
  int checked = 0;
  for (std::size_t n = 0; n <= kScanBlockChars; ++n) {
    for (std::size_t i = 0; i < n; ++i) line[i] = static_cast<char>(enc(rng));
    for (std::size_t at = 0; at <= n; ++at) {
      for (int b = 0; b < 256; b += (n == kScanBlockChars ? 1 : 37)) {
        char damaged[kScanBlockChars + 1];
        std::memcpy(damaged, line, n);
        if (at < n) damaged[at] = static_cast<char>(b);
        const std::string_view payload(damaged, n);
        for (const char sum : {sum_char(payload), static_cast<char>(sum_char(payload) + 1)}) {
          bool chars_ok = true;
          for (char c : payload) chars_ok = chars_ok && is_encoded_char(c);
          const LineVerdict expected = sum != sum_char(payload) ? LineVerdict::kBadSum
                                       : !chars_ok             ? LineVerdict::kBadChar
                                                               : LineVerdict::kOk;
          const LineVerdict got = check_data_line(damaged, n, sum, copy);
          if (got != expected) FAIL("length " << n << ", byte " << b << " at " << at);
          if (got == LineVerdict::kOk && n > 0) CHECK(std::memcmp(copy, damaged, n) == 0);
          ++checked;
        }
        if (at == n) break;
      }
    }
  }
  CHECK(checked > 30000);
}
