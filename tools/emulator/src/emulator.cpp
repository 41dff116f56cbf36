#include "slant/emulator/emulator.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <random>
#include <stdexcept>

#include "slant/hokuyo/transport.hpp"
#include "slant/mavlink/sender.hpp"
#include "slant/mavlink/udp.hpp"
#include "slant/sim/simulator.hpp"

namespace slant::emulator {

namespace {

std::int64_t now_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string errno_text(int e) { return std::strerror(e); }

// The serial side: a pseudo-terminal whose slave stands in for /dev/ttyACM0.
class PtyLink {
 public:
  explicit PtyLink(std::string link) : link_(std::move(link)) {}
  ~PtyLink() { unplug(); }

  // Throws at start-up; returns false later (replug) with `error` set.
  bool plug(std::string& error) {
    const int m = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (m < 0) return fail(error, "posix_openpt: " + errno_text(errno));
    if (::grantpt(m) != 0 || ::unlockpt(m) != 0) {
      const int e = errno;
      ::close(m);
      return fail(error, "grantpt/unlockpt: " + errno_text(e));
    }
    char name[128];
    if (::ptsname_r(m, name, sizeof name) != 0) {
      const int e = errno;
      ::close(m);
      return fail(error, "ptsname: " + errno_text(e));
    }
    // Hold the slave open and raw: no echo of our own output, and the pty lives
    // on between host sessions like a real device node.
    const int s = ::open(name, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (s < 0) {
      const int e = errno;
      ::close(m);
      return fail(error, std::string("open ") + name + ": " + errno_text(e));
    }
    termios tio{};
    ::tcgetattr(s, &tio);
    ::cfmakeraw(&tio);
    ::tcsetattr(s, TCSANOW, &tio);
    // LINK -> slave, replaced atomically; never over something that is not a link.
    struct stat st{};
    if (::lstat(link_.c_str(), &st) == 0 && !S_ISLNK(st.st_mode)) {
      ::close(s);
      ::close(m);
      return fail(error, link_ + " exists and is not a symlink; not replacing it");
    }
    const std::string tmp = link_ + ".tmp" + std::to_string(::getpid());
    ::unlink(tmp.c_str());
    if (::symlink(name, tmp.c_str()) != 0 || ::rename(tmp.c_str(), link_.c_str()) != 0) {
      const int e = errno;
      ::unlink(tmp.c_str());
      ::close(s);
      ::close(m);
      return fail(error, "symlink " + link_ + " -> " + name + ": " + errno_text(e));
    }
    master_ = m;
    slave_ = s;
    slave_name_ = name;
    return true;
  }

  void unplug() {
    if (master_ >= 0) {
      ::unlink(link_.c_str());
      ::close(master_);  // the host's fd hangs up (POLLHUP, EIO)
      ::close(slave_);
      master_ = slave_ = -1;
    }
  }

  int fd() const { return master_; }
  bool plugged() const { return master_ >= 0; }
  const std::string& slave_name() const { return slave_name_; }
  const std::string& link() const { return link_; }

  // > 0 bytes, 0 nothing.
  std::size_t read(char* buf, std::size_t cap) {
    if (master_ < 0) return 0;
    const ssize_t n = ::read(master_, buf, cap);
    return n > 0 ? static_cast<std::size_t>(n) : 0;
  }
  std::size_t write(const char* data, std::size_t n) {
    if (master_ < 0) return n;  // nobody to send to: gone
    const ssize_t w = ::write(master_, data, n);
    return w > 0 ? static_cast<std::size_t>(w) : 0;
  }

 private:
  static bool fail(std::string& error, const std::string& why) {
    error = why;
    return false;
  }
  std::string link_;
  std::string slave_name_;
  int master_ = -1;
  int slave_ = -1;
};

// The Ethernet side: one client at a time, like the UTM-30LX-EW.
class TcpLink {
 public:
  TcpLink(std::string host, std::uint16_t port) : host_(std::move(host)), port_(port) {}
  ~TcpLink() { unplug(); }

  bool plug(std::string& error) {
    sockaddr_storage addr{};
    socklen_t len = 0;
    auto* v4 = reinterpret_cast<sockaddr_in*>(&addr);
    auto* v6 = reinterpret_cast<sockaddr_in6*>(&addr);
    if (::inet_pton(AF_INET, host_.c_str(), &v4->sin_addr) == 1) {
      v4->sin_family = AF_INET;
      v4->sin_port = htons(port_);
      len = sizeof *v4;
    } else if (::inet_pton(AF_INET6, host_.c_str(), &v6->sin6_addr) == 1) {
      v6->sin6_family = AF_INET6;
      v6->sin6_port = htons(port_);
      len = sizeof *v6;
    } else {
      error = "--tcp: '" + host_ + "' is not a numeric IPv4/IPv6 address";
      return false;
    }
    const int fd = ::socket(addr.ss_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
      error = "socket: " + errno_text(errno);
      return false;
    }
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), len) != 0 || ::listen(fd, 4) != 0) {
      const int e = errno;
      ::close(fd);
      error = "listen on " + host_ + ":" + std::to_string(port_) + ": " + errno_text(e);
      return false;
    }
    sockaddr_storage bound{};
    socklen_t blen = sizeof bound;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &blen);
    port_ = ntohs(bound.ss_family == AF_INET ? reinterpret_cast<sockaddr_in*>(&bound)->sin_port
                                             : reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port);
    listen_ = fd;
    return true;
  }

  void unplug() {
    drop_client();
    if (listen_ >= 0) {
      ::close(listen_);
      listen_ = -1;
    }
  }
  // The connection reset: an RST instead of a FIN.
  bool reset_client() {
    if (client_ < 0) return false;
    const linger l{1, 0};
    ::setsockopt(client_, SOL_SOCKET, SO_LINGER, &l, sizeof l);
    drop_client();
    return true;
  }
  void drop_client() {
    if (client_ >= 0) {
      ::close(client_);
      client_ = -1;
    }
  }

  // New client? (a second one is turned away)
  bool accept_client() {
    if (listen_ < 0) return false;
    const int c = ::accept4(listen_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (c < 0) return false;
    if (client_ >= 0) {
      ::close(c);
      return false;
    }
    const int one = 1;
    ::setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    client_ = c;
    return true;
  }

  // > 0 bytes; 0 nothing; sets gone when the client left.
  std::size_t read(char* buf, std::size_t cap, bool& gone) {
    gone = false;
    if (client_ < 0) return 0;
    const ssize_t n = ::recv(client_, buf, cap, 0);
    if (n > 0) return static_cast<std::size_t>(n);
    if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
      drop_client();
      gone = true;
    }
    return 0;
  }
  std::size_t write(const char* data, std::size_t n) {
    if (client_ < 0) return n;  // nobody connected: the bytes go nowhere
    const ssize_t w = ::send(client_, data, n, MSG_NOSIGNAL);
    return w > 0 ? static_cast<std::size_t>(w) : 0;
  }

  int listen_fd() const { return listen_; }
  int client_fd() const { return client_; }
  bool plugged() const { return listen_ >= 0; }
  std::uint16_t port() const { return port_; }
  const std::string& host() const { return host_; }

 private:
  std::string host_;
  std::uint16_t port_;
  int listen_ = -1;
  int client_ = -1;
};

constexpr std::size_t kTruthRing = 8192;
constexpr std::int64_t kHangArmedNs = 50'000'000;

}  // namespace

struct Emulator::Impl {
  EmulatorConfig cfg;
  std::unique_ptr<PtyLink> pty;
  std::unique_ptr<TcpLink> tcp;
  std::unique_ptr<SensorModel> model;
  std::unique_ptr<sim::Simulator> simulator;
  sim::SimScan scan{};
  sim::SimNav nav{};
  sim::Simulator::Event kind = sim::Simulator::Event::kScan;
  bool have_event = false;
  std::int64_t loop_offset_ns = 0;

  mavlink::UdpSocket nav_socket;
  sockaddr_storage nav_to{};
  bool nav_enabled = false;
  mavlink::Sender nav_sender{1, 1};
  std::int64_t next_heartbeat_ns = 0;

  std::mt19937_64 rng;
  std::size_t next_fault = 0;
  bool unplugged = false;
  std::int64_t replug_at_ns = 0;  // model time
  std::int64_t hang_until_ns = 0;
  // hang@: armed at T, begins in the middle of the next scan sent (or 50 ms
  // after T if none comes), for hang_s.
  bool hang_armed = false;
  std::int64_t hang_armed_at_ns = 0;
  double hang_s = 0.0;
  bool rebooting = false;
  std::int64_t reboot_done_ns = 0;  // model time
  std::int64_t burst_until_ns = 0;
  std::int64_t now_t = 0;           // model time of the current loop turn

  // Where each queued scan lies in the output stream, until it is settled.
  struct Span {
    std::uint64_t begin, end;
    bool damaged;
  };
  std::deque<Span> spans;
  std::uint64_t written_to = 0;  // stream position up to which bytes went out

  mutable std::mutex mu;
  std::array<ScanTruth, kTruthRing> truth{};
  std::size_t truth_count = 0;
  std::vector<LinkEvent> events;
  EmulatorStats stats;
  std::uint16_t port = 0;
  std::int64_t host_start_ns = 0;
  std::FILE* truth_file = nullptr;

  ~Impl() {
    if (truth_file) std::fclose(truth_file);
  }

  // With the model time of this turn of the loop (taken before what it did)
  // and the same on the host's CLOCK_MONOTONIC, for tools that time the host's
  // reaction.
  void log(const char* what) const {
    if (cfg.verbose) {
      std::fprintf(stderr, "slant-emulator: %s (t %.3f s, host %.6f s)\n", what,
                   static_cast<double>(now_t) * 1e-9,
                   static_cast<double>(host_start_ns + now_t) * 1e-9);
    }
  }
  void link_event(LinkEvent::Kind k) {
    std::lock_guard<std::mutex> lock(mu);
    events.push_back({k, now_ns()});
  }

  bool fetch_event() {
    have_event = simulator->next(kind, scan, nav);
    if (!have_event) {
      // The flight is over: fly it again, later, so the sensor never falls silent.
      loop_offset_ns += simulator->end_ns();
      simulator = std::make_unique<sim::Simulator>(cfg.scenario);
      simulator->set_pose_override(cfg.pose_override);
      have_event = simulator->next(kind, scan, nav);
    }
    return have_event;
  }
  std::int64_t event_time() const {
    return loop_offset_ns +
           (kind == sim::Simulator::Event::kScan ? scan.t_last_byte_ns : nav.t_arrival_ns);
  }

  void send_nav(std::int64_t t) {
    if (!nav_enabled) return;
    mavlink::FrameBuffer frame{};
    if (t >= next_heartbeat_ns) {
      mavlink::Heartbeat hb;
      hb.type = 2;        // quadrotor
      hb.autopilot = 12;  // PX4
      const std::size_t n = nav_sender.encode_heartbeat(frame.data(), frame.size(), hb);
      if (n) nav_socket.send_to(frame.data(), n, nav_to);
      next_heartbeat_ns = t + 1'000'000'000;
    }
    const auto boot_ms = static_cast<std::uint32_t>(
        nav.time_boot_ms + static_cast<std::uint32_t>(loop_offset_ns / 1'000'000));
    std::size_t n = nav_sender.encode_attitude(frame.data(), frame.size(), boot_ms,
                                               static_cast<float>(nav.roll_rad),
                                               static_cast<float>(nav.pitch_rad),
                                               static_cast<float>(nav.yaw_rad));
    if (n) nav_socket.send_to(frame.data(), n, nav_to);
    n = nav_sender.encode_local_position_ned(
        frame.data(), frame.size(), boot_ms, static_cast<float>(nav.p_ned.x()),
        static_cast<float>(nav.p_ned.y()), static_cast<float>(nav.p_ned.z()),
        static_cast<float>(nav.v_ned.x()), static_cast<float>(nav.v_ned.y()),
        static_cast<float>(nav.v_ned.z()));
    if (n) nav_socket.send_to(frame.data(), n, nav_to);
    std::lock_guard<std::mutex> lock(mu);
    ++stats.nav_messages;
  }

  void do_unplug(std::int64_t t, double duration_s) {
    if (unplugged) return;
    unplugged = true;
    replug_at_ns = t + static_cast<std::int64_t>(duration_s * 1e9);
    if (pty) pty->unplug();
    if (tcp) tcp->unplug();
    model->host_gone();
    link_event(LinkEvent::Kind::kUnplugged);
    log("unplugged");
  }

  void do_replug(std::int64_t t) {
    std::string error;
    const bool ok = pty ? pty->plug(error) : tcp->plug(error);
    if (!ok) {
      if (cfg.verbose) std::fprintf(stderr, "slant-emulator: replug failed: %s\n", error.c_str());
      replug_at_ns = t + 100'000'000;  // try again shortly
      return;
    }
    unplugged = false;
    model->power_cycle(t);
    link_event(LinkEvent::Kind::kReplugged);
    log("replugged");
  }

  void faults_due(std::int64_t t) {
    const auto& plan = cfg.faults.events;
    while (next_fault < plan.size() &&
           static_cast<std::int64_t>(plan[next_fault].at_s * 1e9) <= t) {
      const FaultEvent& e = plan[next_fault++];
      switch (e.kind) {
        case FaultEvent::Kind::kUnplug: do_unplug(t, e.duration_s); break;
        case FaultEvent::Kind::kStall: model->stall_stream(); log("stream stalled"); break;
        case FaultEvent::Kind::kHang:
          hang_armed = true;
          hang_armed_at_ns = t;
          hang_s = e.duration_s;
          break;
        case FaultEvent::Kind::kStatus: model->fail_stream(e.status); log("error status"); break;
        case FaultEvent::Kind::kReboot:
          rebooting = true;
          reboot_done_ns = t + static_cast<std::int64_t>(e.duration_s * 1e9);
          hang_until_ns = std::max(hang_until_ns, reboot_done_ns);
          log("rebooting");
          break;
        case FaultEvent::Kind::kBurst:
          burst_until_ns = t + static_cast<std::int64_t>(e.duration_s * 1e9);
          log("error burst");
          break;
        case FaultEvent::Kind::kReset:
          if (tcp) {
            if (tcp->reset_client()) {
              model->host_gone();
              link_event(LinkEvent::Kind::kClientGone);
              log("connection reset");
            }
          } else {
            do_unplug(t, 0.0);
          }
          break;
      }
    }
    if (hang_armed && t >= hang_armed_at_ns + kHangArmedNs) begin_hang(t, "hanging");
    if (rebooting && t >= reboot_done_ns) {
      rebooting = false;
      model->power_cycle(t);
      log("rebooted");
    }
    if (unplugged && t >= replug_at_ns) do_replug(t);
  }

  void service_input(std::int64_t t) {
    char buf[4096];
    for (int round = 0; round < 16; ++round) {
      std::size_t n = 0;
      if (pty) {
        n = pty->read(buf, sizeof buf);
      } else {
        if (tcp->accept_client()) {
          link_event(LinkEvent::Kind::kClientConnected);
          log("client connected");
        }
        bool gone = false;
        n = tcp->read(buf, sizeof buf, gone);
        if (gone) {
          model->host_gone();
          link_event(LinkEvent::Kind::kClientGone);
          log("client gone");
        }
      }
      if (n == 0) return;
      {
        std::lock_guard<std::mutex> lock(mu);
        stats.commands_bytes += n;
      }
      if (t < hang_until_ns) continue;  // a hung sensor reads nothing
      model->receive(buf, n, t);
    }
  }

  // Scans wholly taken out of the queue are settled: offered intact, offered
  // damaged (a byte changed, or cut short), or never sent.
  void settle_spans() {
    const std::uint64_t gone = model->output().consumed_total();
    std::lock_guard<std::mutex> lock(mu);
    while (!spans.empty() && spans.front().end <= gone) {
      const Span& s = spans.front();
      if (s.end <= written_to) {
        ++(s.damaged ? stats.scans_offered_damaged : stats.scans_offered_intact);
      } else if (s.begin < written_to) {
        ++stats.scans_offered_damaged;
      } else {
        ++stats.scans_not_sent;
      }
      spans.pop_front();
    }
  }

  void mark_damaged(std::uint64_t pos) {
    for (Span& s : spans) {
      if (pos >= s.begin && pos < s.end) {
        s.damaged = true;
        return;
      }
    }
  }

  void begin_hang(std::int64_t t, const char* what) {
    hang_armed = false;
    hang_until_ns = t + static_cast<std::int64_t>(hang_s * 1e9);
    log(what);
  }

  // limit: send at most this many bytes of the queue (the rest waits).
  void flush_output(std::size_t limit = SIZE_MAX) {
    OutputQueue& q = model->output();
    if (unplugged) q.clear();
    settle_spans();
    if (unplugged) return;
    const double rate =
        cfg.faults.corrupt_rate + (now_t < burst_until_ns ? cfg.faults.burst_rate : 0.0);
    char buf[8192];
    std::array<std::uint32_t, 256> hits{};
    for (int round = 0; round < 64 && q.size() > 0 && limit > 0; ++round) {
      const std::size_t n = std::min({q.size(), sizeof buf, limit});
      limit -= n;
      std::memcpy(buf, q.data(), n);
      std::size_t n_hits = 0;
      std::uint64_t corrupted = 0;
      if (rate > 0.0) {
        std::uniform_real_distribution<double> u(0.0, 1.0);
        std::uniform_int_distribution<int> byte(1, 255);
        for (std::size_t i = 0; i < n; ++i) {
          if (u(rng) < rate) {
            buf[i] = static_cast<char>(static_cast<unsigned char>(buf[i]) ^ byte(rng));
            ++corrupted;
            if (n_hits < hits.size()) hits[n_hits++] = static_cast<std::uint32_t>(i);
          }
        }
      }
      const std::uint64_t pos0 = q.consumed_total();
      const std::size_t w = pty ? pty->write(buf, n) : tcp->write(buf, n);
      for (std::size_t k = 0; k < n_hits; ++k) {
        if (hits[k] < w) mark_damaged(pos0 + hits[k]);
      }
      if (n_hits == hits.size()) {
        // More damage than listed: every scan this chunk touched counts as damaged.
        for (Span& s : spans) {
          if (s.begin < pos0 + w && s.end > pos0) s.damaged = true;
        }
      }
      q.consume(w);
      {
        std::lock_guard<std::mutex> lock(mu);
        written_to = pos0 + w;
        stats.bytes_sent += w;
        stats.bytes_corrupted += corrupted;  // counted as attempted
      }
      settle_spans();
      if (w < n) break;
    }
  }

  void record(const SentScan& s) {
    std::lock_guard<std::mutex> lock(mu);
    ScanTruth& slot = truth[truth_count % kTruthRing];
    slot.sent = s;
    slot.host_t_step0_ns = host_start_ns + s.t_step0_ns;
    ++truth_count;
    if (truth_file) {
      std::fprintf(truth_file, "%u,%lld,%d,%d,%d,%u,%llu\n", s.sensor_time_ms,
                   static_cast<long long>(slot.host_t_step0_ns), s.first_step, s.last_step,
                   s.count, s.front_mm, static_cast<unsigned long long>(s.value_sum));
      std::fflush(truth_file);
    }
    stats.scans_sent = model->scans_sent();
    stats.scans_dropped = model->scans_dropped();
  }
};

Emulator::Emulator(EmulatorConfig config) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.cfg = std::move(config);
  if (m.cfg.drift_ppm) m.cfg.scenario.sensor.clock_drift_ppm = *m.cfg.drift_ppm;
  m.simulator = std::make_unique<sim::Simulator>(m.cfg.scenario);  // throws ScenarioError
  m.simulator->set_pose_override(m.cfg.pose_override);
  ModelConfig mc;
  mc.clock_drift_ppm = m.cfg.scenario.sensor.clock_drift_ppm;
  mc.clock_at_zero_ms = sim::Simulator::kSensorTimeAtZeroMs;
  mc.timestamp_at_rear = m.cfg.scenario.sensor.timestamp_at == sim::TimestampAt::kRear;
  mc.start_in_time_mode = m.cfg.faults.start_in_time_mode;
  mc.reply_latency_ns = m.cfg.reply_latency_ns;
  m.model = std::make_unique<SensorModel>(mc);
  m.rng.seed(m.cfg.faults.seed);
  std::string error;
  if (m.cfg.use_tcp) {
    m.tcp = std::make_unique<TcpLink>(m.cfg.tcp_host, m.cfg.tcp_port);
    if (!m.tcp->plug(error)) throw std::runtime_error(error);
    m.port = m.tcp->port();
  } else {
    if (m.cfg.pty_link.empty()) throw std::runtime_error("--pty: no link path given");
    m.pty = std::make_unique<PtyLink>(m.cfg.pty_link);
    if (!m.pty->plug(error)) throw std::runtime_error(error);
  }
  if (!m.cfg.truth_path.empty()) {
    m.truth_file = std::fopen(m.cfg.truth_path.c_str(), "w");
    if (!m.truth_file) {
      throw std::runtime_error("--truth: cannot write " + m.cfg.truth_path + ": " +
                               errno_text(errno));
    }
    std::fprintf(m.truth_file,
                 "sensor_time_ms,host_t_step0_ns,first_step,last_step,count,front_mm,value_sum\n");
  }
  if (!m.cfg.nav_udp.empty()) {
    std::string host;
    std::uint16_t port = 0;
    if (!hokuyo::split_host_port(m.cfg.nav_udp, host, port)) {
      throw std::runtime_error("--nav-udp: '" + m.cfg.nav_udp + "' is not HOST:PORT");
    }
    auto* v4 = reinterpret_cast<sockaddr_in*>(&m.nav_to);
    auto* v6 = reinterpret_cast<sockaddr_in6*>(&m.nav_to);
    bool ipv6 = false;
    if (::inet_pton(AF_INET, host.c_str(), &v4->sin_addr) == 1) {
      v4->sin_family = AF_INET;
      v4->sin_port = htons(port);
    } else if (::inet_pton(AF_INET6, host.c_str(), &v6->sin6_addr) == 1) {
      v6->sin6_family = AF_INET6;
      v6->sin6_port = htons(port);
      ipv6 = true;
    } else {
      throw std::runtime_error("--nav-udp: '" + host + "' is not a numeric address");
    }
    const std::string e = m.nav_socket.open_unbound(ipv6);
    if (!e.empty()) throw std::runtime_error("--nav-udp: " + e);
    m.nav_enabled = true;
  }
}

Emulator::~Emulator() = default;

std::string Emulator::link_description() const {
  if (impl_->pty) return impl_->pty->link() + " -> " + impl_->pty->slave_name();
  return "tcp " + impl_->tcp->host() + ":" + std::to_string(tcp_port());
}

std::uint16_t Emulator::tcp_port() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->port;
}

bool Emulator::find_truth(std::uint32_t sensor_time_ms, ScanTruth& out) const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  const std::size_t n = std::min(impl_->truth_count, kTruthRing);
  for (std::size_t k = 0; k < n; ++k) {
    const ScanTruth& t = impl_->truth[(impl_->truth_count - 1 - k) % kTruthRing];
    if (t.sent.sensor_time_ms == sensor_time_ms) {
      out = t;
      return true;
    }
  }
  return false;
}

std::vector<LinkEvent> Emulator::link_events() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->events;
}

EmulatorStats Emulator::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->stats;
}

void Emulator::run(const std::atomic<bool>& stop, double duration_s) {
  Impl& m = *impl_;
  m.host_start_ns = now_ns();
  if (m.cfg.on_start) m.cfg.on_start(m.host_start_ns);
  m.fetch_event();
  const auto limit_ns = static_cast<std::int64_t>(duration_s * 1e9);
  while (!stop.load(std::memory_order_relaxed)) {
    const std::int64_t t = now_ns() - m.host_start_ns;
    if (limit_ns > 0 && t >= limit_ns) break;
    m.now_t = t;
    m.faults_due(t);
    if (!m.unplugged) m.service_input(t);
    bool hung = t < m.hang_until_ns;
    if (!hung) m.model->advance(t);
    while (m.have_event && m.event_time() <= t) {
      if (m.kind == sim::Simulator::Event::kScan) {
        SentScan s;
        const std::uint64_t before = m.model->output().committed_total();
        if (!m.unplugged && !hung &&
            m.model->sweep(m.loop_offset_ns + m.scan.t_step0_ns, m.scan.range_mm.data(), &s,
                           m.cfg.scenario.sensor.detection_threshold > 0.0 ? m.scan.intensity.data() : nullptr)) {
          m.record(s);
          const std::uint64_t after = m.model->output().committed_total();
          if (after > before) m.spans.push_back({before, after, false});
          if (m.hang_armed) {
            // Hang in the middle of this scan: its first half goes out.
            m.flush_output(m.model->output().size() - static_cast<std::size_t>(after - before) / 2);
            m.begin_hang(t, "hanging mid-scan");
            hung = true;
          }
        } else {
          std::lock_guard<std::mutex> lock(m.mu);
          m.stats.scans_dropped = m.model->scans_dropped();
        }
      } else {
        m.send_nav(t);
      }
      m.fetch_event();
    }
    if (hung) {
      m.model->output().clear();
    } else {
      m.flush_output();
    }
    // Sleep until the next thing to do, or input.
    std::int64_t wake = m.have_event ? m.event_time() : t + 10'000'000;
    if (m.next_fault < m.cfg.faults.events.size()) {
      wake = std::min(wake, static_cast<std::int64_t>(m.cfg.faults.events[m.next_fault].at_s * 1e9));
    }
    if (m.unplugged) wake = std::min(wake, m.replug_at_ns);
    if (m.rebooting) wake = std::min(wake, m.reboot_done_ns);
    if (m.cfg.reply_latency_ns > 0) wake = std::min(wake, t + m.cfg.reply_latency_ns / 4 + 1);
    wake = std::min(wake, t + 20'000'000);
    std::array<pollfd, 2> fds{};
    nfds_t nfds = 0;
    const bool output_waiting = m.model->output().size() > 0 && !m.unplugged;
    if (m.pty && m.pty->plugged()) {
      fds[nfds++] = {m.pty->fd(), static_cast<short>(POLLIN | (output_waiting ? POLLOUT : 0)), 0};
    }
    if (m.tcp && m.tcp->plugged()) {
      fds[nfds++] = {m.tcp->listen_fd(), POLLIN, 0};
      if (m.tcp->client_fd() >= 0) {
        fds[nfds++] = {m.tcp->client_fd(),
                       static_cast<short>(POLLIN | (output_waiting ? POLLOUT : 0)), 0};
      }
    }
    const std::int64_t wait = std::max<std::int64_t>(0, wake - (now_ns() - m.host_start_ns));
    timespec ts{static_cast<time_t>(wait / 1'000'000'000), static_cast<long>(wait % 1'000'000'000)};
    ::ppoll(fds.data(), nfds, &ts, nullptr);
  }
}

}  // namespace slant::emulator
