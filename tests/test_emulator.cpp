// The emulated UTM-30LX answers SCIP 2.0 as the real one does (model level, no
// I/O), and --faults specs parse.
#include <array>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "slant/emulator/faults.hpp"
#include "slant/emulator/sensor_model.hpp"
#include "slant/hokuyo/parser.hpp"

using namespace slant;
using namespace slant::emulator;
using namespace slant::hokuyo;

namespace {

struct Reply {
  std::string echo, status;
  std::vector<std::string> payloads;
};

class Host : public ScipListener {
 public:
  explicit Host(SensorModel& m) : model_(m), parser_(*this) {}
  // Sends a command at t and collects what comes back.
  void send(const std::string& line, std::int64_t t_ns = 0) {
    model_.receive(line.data(), line.size(), t_ns);
    drain();
  }
  void drain() {
    OutputQueue& q = model_.output();
    parser_.feed(q.data(), q.size());
    q.consume(q.size());
  }
  void on_scan(const Scan& s, const ScipReplyInfo& info) override {
    scans.push_back(s);
    scan_echoes.emplace_back(info.echo);
  }
  void on_reply(const ScipReplyInfo& info, const ScipReplyLines& lines) override {
    Reply r{std::string(info.echo), std::string(info.status), {}};
    for (const ScipLine& l : lines) r.payloads.emplace_back(l.payload);
    replies.push_back(r);
    if (info.command == ScipCommand::kPP) pp_ok = parse_sensor_parameters(lines, params).ok;
    if (info.command == ScipCommand::kTM && info.tm_code == 1) tm1_ok = parse_tm1_time(lines, tm1);
  }
  void on_error(const ScipError&) override { ++errors; }

  std::string last_status() const { return replies.empty() ? "" : replies.back().status; }

  std::vector<Reply> replies;
  std::vector<Scan> scans;
  std::vector<std::string> scan_echoes;
  SensorParameters params;
  bool pp_ok = false;
  bool tm1_ok = false;
  std::uint32_t tm1 = 0;
  int errors = 0;

 private:
  SensorModel& model_;
  ScipParser parser_;
};

std::vector<std::uint32_t> ramp() {
  std::vector<std::uint32_t> r(kMaxSteps);
  for (int i = 0; i < kMaxSteps; ++i) r[static_cast<std::size_t>(i)] = 1000u + static_cast<std::uint32_t>(i);
  return r;
}

}  // namespace

TEST_CASE("emulator model: VV, PP and II answers") {
  SensorModel m{ModelConfig{}};
  Host h(m);
  h.send("VV\nPP\nII\n", 2'000'000'000);
  REQUIRE(h.replies.size() == 3);
  CHECK(h.replies[0].status == "00");
  CHECK(h.replies[0].payloads.size() == 5);
  REQUIRE(h.pp_ok);
  CHECK(h.params.amin == 0);
  CHECK(h.params.amax == 1080);
  CHECK(h.params.afrt == 540);
  CHECK(h.params.ares == 1440);
  CHECK(h.params.dmin_mm == 23);
  CHECK(h.params.dmax_mm == 30000);
  CHECK(h.params.scan_rpm == 2400);
  CHECK(h.replies[2].payloads[1] == "LASR:OFF");
  CHECK(h.replies[2].payloads[5] == "TIME:001B58");  // 5000 + 2000 ms
  CHECK(h.errors == 0);
}

TEST_CASE("emulator model: SCIP2.0, unknown commands, BM and QT") {
  SensorModel m{ModelConfig{}};
  Host h(m);
  h.send("SCIP2.0\n");
  CHECK(h.last_status() == "0E");
  h.send("XX\n");
  CHECK(h.last_status() == "0E");
  h.send("%ST\n");  // a UST command
  CHECK(h.last_status() == "0E");
  h.send("BM\n");
  CHECK(h.last_status() == "00");
  CHECK(m.laser_on());
  h.send("BM;tag1\n");
  CHECK(h.last_status() == "02");
  CHECK(h.replies.back().echo == "BM;tag1");
  h.send("BM;01234567890123456789\n");  // tag longer than 16
  CHECK(h.last_status() == "0G");
  h.send("QT\r\n");  // CRLF accepted
  CHECK(h.last_status() == "00");
  CHECK_FALSE(m.laser_on());
  h.send("VVX\n");
  CHECK(h.last_status() == "0C");
}

TEST_CASE("emulator model: errors for bad scan parameters") {
  SensorModel m{ModelConfig{}};
  Host h(m);
  h.send("MD0000108101000\n");
  CHECK(h.last_status() == "04");  // end step out of range
  h.send("MD1000000001000\n");
  CHECK(h.last_status() == "05");  // end < start
  h.send("MD00001080\n");
  CHECK(h.last_status() == "0C");  // wrong length
  h.send("MD000a108001000\n");
  CHECK(h.last_status() == "01");
  h.send("MD00001080010x0\n");
  CHECK(h.last_status() == "07");
  h.send("GD0000108001\n");
  CHECK(h.last_status() == "10");  // laser off
  CHECK_FALSE(m.streaming());
  CHECK(h.errors == 0);
}

TEST_CASE("emulator model: TM0, TM1, TM2 with a drifting clock") {
  ModelConfig cfg;
  cfg.clock_drift_ppm = 100.0;
  SensorModel m{cfg};
  Host h(m);
  h.send("TM1\n");
  CHECK(h.last_status() == "04");  // not in time-adjust mode
  h.send("TM2\n");
  CHECK(h.last_status() == "03");
  h.send("TM3\n");
  CHECK(h.last_status() == "01");
  h.send("TM0\n");
  CHECK(h.last_status() == "00");
  h.send("TM0\n");
  CHECK(h.last_status() == "02");
  h.send("BM\n");
  CHECK(h.last_status() == "0E");  // refused in TM mode
  h.send("QT\n");
  CHECK(h.last_status() == "0E");
  h.send("TM1\n", 1000LL * 1'000'000'000);  // 1000 s later
  REQUIRE(h.tm1_ok);
  CHECK(h.tm1 == 5000u + 1'000'100u);  // 100 ppm fast: 100 ms ahead after 1000 s
  h.send("TM2\n");
  CHECK(h.last_status() == "00");
  CHECK_FALSE(m.time_mode());
}

TEST_CASE("emulator model: a sensor left in time-adjust mode answers QT with 0E") {
  ModelConfig cfg;
  cfg.start_in_time_mode = true;
  SensorModel m{cfg};
  Host h(m);
  h.send("QT\n");
  CHECK(h.last_status() == "0E");
  h.send("TM2\n");
  CHECK(h.last_status() == "00");
  h.send("QT\n");
  CHECK(h.last_status() == "00");
}

TEST_CASE("emulator model: a second command of a type not yet answered is refused") {
  ModelConfig cfg;
  cfg.reply_latency_ns = 50'000'000;
  SensorModel m{cfg};
  Host h(m);
  h.send("VV\nVV\nPP\n", 0);
  REQUIRE(h.replies.size() == 1);
  CHECK(h.replies[0].echo == "VV");
  CHECK(h.replies[0].status == "0B");
  m.advance(49'000'000);
  h.drain();
  CHECK(h.replies.size() == 1);
  m.advance(50'000'000);
  h.drain();
  REQUIRE(h.replies.size() == 3);
  CHECK(h.replies[1].echo == "VV");
  CHECK(h.replies[1].status == "00");
  CHECK(h.replies[2].echo == "PP");
  // Once answered, the same command is fine again.
  h.send("VV\n", 60'000'000);
  m.advance(110'000'000);
  h.drain();
  CHECK(h.replies.back().status == "00");
}

TEST_CASE("emulator model: MD streams from the next sweep, a finite count counts down") {
  SensorModel m{ModelConfig{}};
  Host h(m);
  const auto r = ramp();
  h.send("MD0000108001003\n", 10'000'000);
  REQUIRE(h.replies.size() == 1);
  CHECK(h.replies[0].status == "00");
  CHECK(m.laser_on());
  CHECK_FALSE(m.sweep(5'000'000, r.data()));  // began before the request
  SentScan sent;
  for (int i = 0; i < 5; ++i) m.sweep(25'000'000LL * (i + 1), r.data(), i == 0 ? &sent : nullptr);
  h.drain();
  REQUIRE(h.scans.size() == 3);
  CHECK(h.scan_echoes == std::vector<std::string>{"MD0000108001002", "MD0000108001001",
                                                  "MD0000108001000"});
  CHECK_FALSE(m.streaming());
  CHECK(h.scans[0].count == 1081);
  CHECK(h.scans[0].range_mm[540] == 1540);
  CHECK(h.scans[0].sensor_time_ms == 5025);
  CHECK(sent.front_mm == 1540);
  CHECK(sent.sensor_time_ms == 5025);
  CHECK(h.scans[2].sensor_time_ms == 5075);
}

TEST_CASE("emulator model: cluster, skip interval, ME intensities, MS 12-bit values") {
  SensorModel m{ModelConfig{}};
  Host h(m);
  auto r = ramp();
  r[541] = 2;  // an error code inside a cluster: the valid neighbour wins
  h.send("MD0000108002100;x\n");
  for (int i = 1; i <= 4; ++i) m.sweep(25'000'000LL * i, r.data());
  h.drain();
  REQUIRE(h.scans.size() == 2);  // every other sweep
  CHECK(h.scans[0].count == 541);
  CHECK(h.scans[0].range_mm[0] == 1000);
  CHECK(h.scans[0].range_mm[270] == 1540);  // steps 540, 541
  CHECK(h.scan_echoes[0] == "MD0000108002100;x");
  h.send("QT\nME0100020001000\n", 200'000'000);
  m.sweep(225'000'000, r.data());
  h.drain();
  REQUIRE(h.scans.size() == 3);
  CHECK(h.scans[2].has_intensity);
  CHECK(h.scans[2].count == 101);
  CHECK(h.scans[2].intensity[0] > 0);
  // The simulator's intensities, where it gives them, are sent as they are.
  std::array<std::uint32_t, slant::kMaxSteps> given{};
  given[100] = 1234;
  given[101] = 77;
  h.send("QT\nME0100020001001\n", 250'000'000);
  m.sweep(275'000'000, r.data(), nullptr, given.data());
  h.drain();
  REQUIRE(h.scans.size() == 4);
  CHECK(h.scans[3].intensity[0] == 1234);
  CHECK(h.scans[3].intensity[1] == 77);
  CHECK(h.scans[3].intensity[2] == 0);
  h.scans.pop_back();
  r[300] = 20000;
  h.send("QT\nMS0300030001000\n", 300'000'000);
  m.sweep(325'000'000, r.data());
  h.drain();
  REQUIRE(h.scans.size() == 4);
  CHECK(h.scans[3].range_mm[0] == 4095);  // 12 bits
  CHECK(h.errors == 0);
}

TEST_CASE("emulator model: GD answers with the next sweep") {
  SensorModel m{ModelConfig{}};
  Host h(m);
  const auto r = ramp();
  h.send("BM\nGD0540054000\n", 1'000'000);
  m.sweep(25'000'000, r.data());
  m.sweep(50'000'000, r.data());
  h.drain();
  REQUIRE(h.scans.size() == 1);
  CHECK(h.scans[0].count == 1);
  CHECK(h.scans[0].range_mm[0] == 1540);
}

TEST_CASE("emulator model: error status, hardware fault until RS, RS resets the clock, RB twice") {
  SensorModel m{ModelConfig{}};
  Host h(m);
  h.send("MD0000108001000\n");
  m.fail_stream("21");
  h.drain();
  CHECK(h.last_status() == "21");
  CHECK_FALSE(m.streaming());
  h.send("MD0000108001000\n");
  m.fail_stream("55");
  h.drain();
  CHECK(h.last_status() == "55");
  h.send("MD0000108001000\n");
  CHECK(h.last_status() == "55");  // refused until RS
  h.send("BM\n");
  CHECK(h.last_status() == "01");
  h.send("RS\n", 3'000'000'000);
  CHECK(h.last_status() == "00");
  CHECK(m.sensor_time_ms(3'000'000'000) == 0);  // timer reset
  CHECK(m.sensor_time_ms(3'500'000'000) == 500);
  h.send("MD0000108001000\n", 3'500'000'000);
  CHECK(h.last_status() == "00");
  h.send("RB\n", 4'000'000'000);
  CHECK(h.last_status() == "01");
  h.send("RB\n", 4'500'000'000);
  CHECK(h.last_status() == "00");
  CHECK_FALSE(m.streaming());
}

TEST_CASE("emulator faults: spec parsing") {
  const FaultPlan p = parse_faults("corrupt=1e-4,status@3:50,unplug@2:0.5,tm-mode,stall@9,hang@4,seed=7");
  CHECK(p.corrupt_rate == Approx(1e-4));
  CHECK(p.start_in_time_mode);
  CHECK(p.seed == 7);
  REQUIRE(p.events.size() == 4);
  CHECK(p.events[0].kind == FaultEvent::Kind::kUnplug);
  CHECK(p.events[0].at_s == 2.0);
  CHECK(p.events[0].duration_s == 0.5);
  CHECK(p.events[1].kind == FaultEvent::Kind::kStatus);
  CHECK(p.events[1].status == "50");
  CHECK(p.events[2].kind == FaultEvent::Kind::kHang);
  CHECK(p.events[2].duration_s == 2.0);
  CHECK(p.events[3].kind == FaultEvent::Kind::kStall);
  CHECK(parse_faults("").events.empty());
  CHECK_THROWS_WITH(parse_faults("unplug"), Catch::Contains("'unplug'"));
  CHECK_THROWS_WITH(parse_faults("explode@3"), Catch::Contains("unknown fault 'explode'"));
  CHECK_THROWS_WITH(parse_faults("corrupt=lots"), Catch::Contains("not a non-negative number"));
  CHECK_THROWS_WITH(parse_faults("status@1:123"), Catch::Contains("two characters"));
  const FaultPlan q = parse_faults("reset@6,burst@2:0.3,reboot@4,burst@1");
  REQUIRE(q.events.size() == 4);
  CHECK(q.events[0].kind == FaultEvent::Kind::kBurst);
  CHECK(q.events[0].duration_s == 0.1);
  CHECK(q.events[1].kind == FaultEvent::Kind::kBurst);
  CHECK(q.events[1].duration_s == 0.3);
  CHECK(q.events[2].kind == FaultEvent::Kind::kReboot);
  CHECK(q.events[2].duration_s == 1.0);
  CHECK(q.events[3].kind == FaultEvent::Kind::kReset);
  CHECK(q.burst_rate == Approx(0.1));
  CHECK_THROWS_WITH(parse_faults("reset@1:2"), Catch::Contains("reset takes no duration"));
}
