#include "daemon.hpp"

#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iomanip>
#include <limits>
#include <sstream>

#include "slant/slog/format.hpp"

namespace slant::daemon {

namespace {

constexpr int kNavDatagramsPerWake = 64;  // bound on the work one wake-up may do
constexpr int kBoxesPerOutput = 32;       // nearest boxes sent per box output
constexpr double kBoxOutputHz = 5.0;
constexpr std::uint8_t kSeverityError = 3;
constexpr std::uint8_t kSeverityWarning = 4;
constexpr std::int64_t kRecordingStallNs = 2'000'000'000;  // no record written: stalled
constexpr std::int64_t kNoiseRepeatNs = 10'000'000'000;  // "link noisy" at most this often
constexpr std::uint8_t kMavStateCritical = 5;

// Minor + major page faults of the calling thread so far (one syscall).
std::int64_t thread_page_faults() {
  rusage ru{};
  if (::getrusage(RUSAGE_THREAD, &ru) != 0) return 0;
  return static_cast<std::int64_t>(ru.ru_minflt) + static_cast<std::int64_t>(ru.ru_majflt);
}

// Resident memory now and at its peak (VmRSS, VmHWM of /proc/self/status)
// [KiB]; 0 where unreadable. For the summary only: not on the loop's path.
struct ResidentMemory {
  double now_kib = 0.0, peak_kib = 0.0;
};
ResidentMemory resident_memory() {
  ResidentMemory m;
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return m;
  char line[256];
  while (std::fgets(line, sizeof line, f)) {
    if (std::strncmp(line, "VmRSS:", 6) == 0) m.now_kib = std::atof(line + 6);
    if (std::strncmp(line, "VmHWM:", 6) == 0) m.peak_kib = std::atof(line + 6);
  }
  std::fclose(f);
  return m;
}

std::int64_t to_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

const char* scanner_state_name(mavlink::ScannerState s) {
  switch (s) {
    case mavlink::ScannerState::kUnknown: return "unknown";
    case mavlink::ScannerState::kConnecting: return "connecting";
    case mavlink::ScannerState::kStarting: return "starting";
    case mavlink::ScannerState::kStreaming: return "streaming";
    case mavlink::ScannerState::kStalled: return "stalled";
    case mavlink::ScannerState::kFailed: return "failed";
  }
  return "?";
}

const char* gate_state_name(mavlink::GateState s) {
  switch (s) {
    case mavlink::GateState::kNone: return "none";
    case mavlink::GateState::kTentative: return "tentative";
    case mavlink::GateState::kConfirmed: return "confirmed";
    case mavlink::GateState::kPassed: return "passed";
  }
  return "?";
}

double ms(std::int64_t ns) { return static_cast<double>(ns) * 1e-6; }

}  // namespace

Daemon::Daemon(const DaemonOptions& options)
    : options_(options),
      config_(options.config),
      period_ns_(to_ns(1.0 / options.config.realtime.rate_hz)),
      nav_timeout_ns_(to_ns(options.config.links.nav_timeout_s)),
      sender_(static_cast<std::uint8_t>(options.config.links.sysid),
              static_cast<std::uint8_t>(options.config.links.compid),
              options.config.links.mavlink1 ? mavlink::Protocol::kV1 : mavlink::Protocol::kV2),
      streams_(options.config.links.autopilot_rate_hz,
               static_cast<std::uint8_t>(options.config.links.nav_sources.empty()
                                             ? 1
                                             : options.config.links.nav_sources[0].sysid),
               static_cast<std::uint8_t>(
                   options.config.links.nav_sources.empty() ||
                           options.config.links.nav_sources[0].compid == 0
                       ? 1
                       : options.config.links.nav_sources[0].compid)),
      schedule_(to_ns(1.0 / options.config.realtime.rate_hz)),
      log_(128) {
  if (!(config_.realtime.rate_hz > 0.0) || config_.realtime.rate_hz > 1000.0) {
    throw StartupError("[realtime] rate_hz: must be within (0, 1000]");
  }
  std::string e;
  if (!config_.links.autopilot.empty()) {
    // One link both ways, in the place of nav_udp and out_udp.
    try {
      autopilot_ = std::make_unique<AutopilotLink>(config_.links.autopilot);
    } catch (const std::exception& ex) {
      throw StartupError(ex.what());
    }
    e = autopilot_->open();
    if (!e.empty() && !autopilot_->is_serial()) {
      throw StartupError("autopilot link ([links] autopilot): " + e);
    }
    if (!e.empty()) log("autopilot link: %s (trying again once a second)", e.c_str());
  } else {
    e = nav_socket_.bind(config_.links.nav_udp);
    if (!e.empty()) throw StartupError("navigation link (--nav-udp / [links] nav_udp): " + e);
  }
  bool port_given = false;
  copy_out_ = autopilot_ && config_.links.autopilot_copy_to_out_udp;
  if ((!autopilot_ || copy_out_) &&
      (!mavlink::parse_udp_address(config_.links.out_udp, out_to_, port_given) || !port_given)) {
    throw StartupError("output link (--out-udp / [links] out_udp): '" + config_.links.out_udp +
                       "' is not a numeric IP:PORT");
  }
  if (!config_.links.nav_source_address.empty()) {
    bool source_port = false;
    if (!mavlink::parse_udp_address(config_.links.nav_source_address, nav_source_,
                                    source_port)) {
      throw StartupError("[links] nav_source_address: '" + config_.links.nav_source_address +
                         "' is not a numeric IP or IP:PORT");
    }
    check_nav_source_ = true;
    check_nav_source_port_ = source_port;
  }
  e = out_socket_.open_unbound(out_to_.ss_family == AF_INET6);
  if (!e.empty()) throw StartupError("output link: " + e);
  if (!config_.links.signing_key_hex.empty()) {
    const mavlink::NavDecoderConfig nc = nav_decoder_config(config_.links);
    sender_.enable_signing(*nc.signing_key, 0, mavlink::signing_timestamp_now());
  }
  try {
    chain_ = std::make_unique<OnboardChain>(
        config_, [this](const ScanResult& r, const Scan&, std::int64_t t_arrival_ns) {
          on_scan(r, t_arrival_ns);
        });
  } catch (const std::exception& ex) {
    throw StartupError(std::string("navigation decoder: ") + ex.what());
  }
  const std::string record_path =
      options_.record_path.empty() ? config_.recording.path : options_.record_path;
  if (!record_path.empty()) {
    recorder_ = std::make_unique<Recorder>(
        record_path, to_ns(config_.recording.fsync_interval_s),
        static_cast<std::size_t>(std::max(16, config_.recording.queue_records)));
  }
  height_range_ = height_range(config_.pipeline.mount.kappa_rad, config_.pipeline.max_range_m);
  sectors_.max_cm = static_cast<std::uint16_t>(
      std::clamp(config_.pipeline.max_range_m * 100.0, 100.0, 60000.0));
  sectors_.kappa_rad = config_.pipeline.mount.kappa_rad;
  datagram_.resize(65536);  // the largest UDP datagram: nothing is ever cut short
  box_order_.reserve(static_cast<std::size_t>(std::max(1, config_.pipeline.boxes.capacity)));
}

Daemon::~Daemon() {
  if (scanner_) scanner_->stop();
  housekeeping_stop_.store(true);
  housekeeping_thread_.join();
  if (recorder_) recorder_->stop();
  // A writer stuck in a hung disk still uses its Recorder: leave it to the
  // process's end.
  if (recorder_ && recorder_->abandoned()) static_cast<void>(recorder_.release());
}

void Daemon::set_scanner(std::unique_ptr<hokuyo::Transport> transport) {
  scanner_ = std::make_unique<ScannerLink>(std::move(transport), driver_config(config_.scanner),
                                           config_.realtime,
                                           recorder_ ? &recorder_->scanner_queue() : nullptr);
}

std::string Daemon::meta_text(bool must, bool& ready) const {
  const bool known =
      scanner_ && scanner_->counters().has_parameters.load(std::memory_order_acquire);
  ready = known || must;
  if (!ready) return {};
  Config c = config_;
  c.links.signing_key_hex.clear();  // a recording must not carry the key
  std::ostringstream o;
  o << "# recorded by slantd " << "\n[sensor]\nmodel = \"" << (known ? scanner_->model() : "")
    << "\"\n";
  if (!known) o << "# the sensor had not answered PP when the recording began\n";
  o << "\n[daemon]\nsoftware = \"slantd\"\nrate_hz = " << config_.realtime.rate_hz << "\n";
  if (!options_.meta_note.empty()) {
    o << "note = \"";
    for (char ch : options_.meta_note) {
      if (ch == '"' || ch == '\\') o << '\\';
      if (ch != '\n') o << ch;
    }
    o << "\"\n";
  }
  o << "\n" << to_toml(c);
  return o.str();
}

bool Daemon::nav_fresh(std::int64_t now_ns, std::int64_t* age_ns) const {
  const NavBuffer& nav = chain_->nav();
  if (!nav.has_attitude() || !nav.has_position()) {
    if (age_ns) *age_ns = -1;
    return false;
  }
  const std::int64_t newest = std::min(nav.newest_attitude_ns(), nav.newest_position_ns());
  const std::int64_t age = std::max<std::int64_t>(0, now_ns - newest);
  if (age_ns) *age_ns = age;
  return age <= nav_timeout_ns_;
}

int Daemon::run(const std::atomic<bool>& stop) {
  if (!scanner_) throw StartupError("no scanner link set");
  for (const std::string& line : apply_memory_lock(config_.realtime)) {
    std::fprintf(stderr, "slantd: %s\n", line.c_str());
  }
  for (const std::string& line : apply_thread_realtime(config_.realtime, "loop")) {
    std::fprintf(stderr, "slantd: %s\n", line.c_str());
  }
  if (recorder_) {
    recorder_->start([this](std::string& meta, bool must) {
      bool ready = false;
      meta = meta_text(must, ready);
      return ready;
    });
  }
  scanner_->start();
  housekeeping_stop_.store(false);
  housekeeping_thread_.start("slantd-status", [this] { housekeeping(); });

  start_ns_ = monotonic_now_ns();
  next_second_ns_ = start_ns_ + 1'000'000'000;
  record_event(start_ns_, "slantd: started");
  schedule_.start(start_ns_ + period_ns_);
  const std::int64_t duration_ns = options_.duration_s > 0 ? to_ns(options_.duration_s) : 0;
  if (autopilot_) {
    log("running at %.1f Hz; scanner %s; autopilot link %s (navigation in, results out)",
        config_.realtime.rate_hz, scanner_->link_name().c_str(), autopilot_->name().c_str());
  } else {
    log("running at %.1f Hz; scanner %s; navigation on %s (port %u); results to %s",
        config_.realtime.rate_hz, scanner_->link_name().c_str(), config_.links.nav_udp.c_str(),
        static_cast<unsigned>(nav_port()), config_.links.out_udp.c_str());
  }

  while (!stop.load(std::memory_order_relaxed)) {
    const std::int64_t deadline = schedule_.deadline_ns();
    timer_.acknowledge();  // an expiry left from an overrun cycle is stale
    timer_.arm(deadline);
    std::int64_t now = monotonic_now_ns();
    while (now < deadline && !stop.load(std::memory_order_relaxed)) {
      std::array<pollfd, 3> fds{{{timer_.fd(), POLLIN, 0},
                                 {nav_socket_.fd(), POLLIN, 0},
                                 {autopilot_ ? autopilot_->fd() : -1, POLLIN, 0}}};
      const timespec guard{1, 0};
      ::ppoll(fds.data(), fds.size(), &guard, nullptr);
      // Navigation is read as it comes, so each datagram is stamped on arrival.
      if (fds[1].revents & POLLIN) drain_nav(kNavDatagramsPerWake);
      if (fds[2].revents & POLLIN) drain_autopilot();
      // A hung-up tty stays "readable" and reads 0 bytes: what was there is
      // taken above, then the port is closed (and opened again once a second).
      if (fds[2].revents & (POLLHUP | POLLERR)) autopilot_->fault("hung up (unplugged?)");
      if (fds[0].revents & POLLIN) timer_.acknowledge();
      now = monotonic_now_ns();
    }
    if (stop.load(std::memory_order_relaxed)) break;
    wake_.add(now - deadline);
    const std::int64_t cpu0 = thread_cpu_ns();
    cycle(now);
    const std::int64_t end = monotonic_now_ns();
    const std::int64_t cpu = thread_cpu_ns() - cpu0;
    cycle_.add(end - now);
    cycle_cpu_.add(cpu);
    const std::int64_t missed = schedule_.finish_cycle(end);
    if (missed > 0) {
      log("cycle %" PRIu64 " overran: woke %.2f ms late, worked %.2f ms (%.2f ms CPU, %d scan%s);"
          " %" PRId64 " deadline%s skipped",
          cycle_index_, ms(now - deadline), ms(end - now), ms(cpu), scans_this_cycle_,
          scans_this_cycle_ == 1 ? "" : "s", missed, missed == 1 ? "" : "s");
    }
    if (duration_ns > 0 && end - start_ns_ >= duration_ns) break;
  }

  if (cycle_hook_) cycle_hook_(kLoopEnded);
  scanner_->stop();
  const std::int64_t end_ns = monotonic_now_ns();
  take_events();
  update_status(end_ns);
  record_event(end_ns, "slantd: stopped");
  housekeeping_stop_.store(true);
  housekeeping_thread_.join();
  int rc = 0;
  if (recorder_) {
    recorder_->stop();
    status_.records_written = recorder_->counters().written.load();
    const std::string error = recorder_->error();
    if (!error.empty()) {
      std::fprintf(stderr, "slantd: recording: %s\n", error.c_str());
      rc = 1;
    }
  }
  return rc;
}

void Daemon::cycle(std::int64_t now_ns) {
  ++cycle_index_;
  if (cycle_hook_) cycle_hook_(cycle_index_);
  scans_this_cycle_ = 0;
  drain_nav(kNavDatagramsPerWake);
  if (autopilot_) autopilot_cycle(now_ns);
  take_events();
  take_scans();

  const bool nav_ok = nav_fresh(now_ns, nullptr);
  if (nav_ok != last_nav_ok_) {
    if (nav_ok) {
      log("navigation %s", nav_ever_ok_ ? "fresh again" : "received");
      if (nav_ever_ok_) statustext(mavlink::kMavSeverityInfo, "slant: navigation back");
      nav_ever_ok_ = true;
    } else {
      log("navigation lost: nothing newer than %.0f ms; height and positions invalid",
          ms(nav_timeout_ns_));
      statustext(kSeverityError, "slant: navigation lost, outputs invalid");
    }
    last_nav_ok_ = nav_ok;
  }

  if (nav_ok) publish_obstacles(now_ns);
  const auto box_every = static_cast<std::uint64_t>(
      std::max(1L, std::lround(config_.realtime.rate_hz / kBoxOutputHz)));
  if (nav_ok && cycle_index_ % box_every == 0) publish_boxes_and_gate(now_ns);
  if (now_ns >= next_second_ns_) {
    // On the 1 s grid from the start, whatever cycles were skipped.
    next_second_ns_ += ((now_ns - next_second_ns_) / 1'000'000'000 + 1) * 1'000'000'000;
    update_status(now_ns);
    publish_health(now_ns);
    // A noisy scanner link: said when it starts and every 10 s while it lasts.
    if (status_.link_noisy && (!noise_said_ || now_ns - noise_said_ns_ >= kNoiseRepeatNs)) {
      char text[51];
      std::snprintf(text, sizeof text, "slant: link noisy: %.0f %% of scans damaged",
                    status_.link_damaged_pct);
      statustext(kSeverityWarning, text);
      log("scanner link noisy: %.1f %% of the scans of the last %d s damaged (%" PRIu64
          " damaged frames, %" PRIu64 " damaged answers, %" PRIu64 " commands sent again so far)",
          status_.link_damaged_pct, Status::kNoiseWindowS, status_.link_frames_damaged,
          status_.link_replies_damaged, status_.link_command_retries);
      noise_said_ = true;
      noise_said_ns_ = now_ns;
    } else if (!status_.link_noisy && noise_said_ && status_.link_damaged_pct >= 0.0) {
      statustext(mavlink::kMavSeverityInfo, "slant: scanner link clean again");
      log("scanner link clean again");
      noise_said_ = false;
    }
    // A recorder that cannot keep up (a slow or hung disk): said once a second at most.
    const std::uint64_t dropped = status_.record_drops - record_drops_reported_;
    if (dropped > 0) {
      log("recording: %" PRIu64 " records dropped in the last second (the recorder is not keeping"
          " up: slow or hung disk?)", dropped);
      if (!recording_dropping_) {  // once per episode
        statustext(kSeverityWarning, "slant: recording dropping records");
      }
    }
    recording_dropping_ = dropped > 0;
    record_drops_reported_ = status_.record_drops;
    if (recorder_) {
      // Records are queued every cycle: a writer that writes none for a while
      // is stuck (a hung or very slow disk), long before the queues fill.
      const std::uint64_t written = recorder_->counters().written.load(std::memory_order_relaxed);
      if (written != records_written_seen_) {
        records_written_seen_ = written;
        records_written_at_ns_ = now_ns;
        if (recording_stalled_) log("recording writes again");
        recording_stalled_ = false;
      } else if (written > 0 && !recording_stalled_ && !recorder_->failed() &&
                 now_ns - records_written_at_ns_ >= kRecordingStallNs) {
        statustext(kSeverityWarning, "slant: recording stalled, disk not writing");
        log("recording: nothing written for %.1f s (a hung or very slow disk?); records queue up,"
            " then are dropped", ms(now_ns - records_written_at_ns_) * 1e-3);
        recording_stalled_ = true;
      }
    }
    if (recorder_ && !recording_failed_said_ && recorder_->failed()) {
      statustext(kSeverityError, "slant: recording failed, not recording");
      log("recording failed (the reason is on stderr above); flying on without it");
      recording_failed_said_ = true;
    }
  }
}

void Daemon::drain_autopilot() {
  if (autopilot_) autopilot_->poll(*this);
}

void Daemon::on_bytes(const std::uint8_t* data, std::size_t n, std::int64_t arrival_ns,
                      const sockaddr* from, socklen_t from_len) {
  if (recorder_ && !recorder_->loop_queue().push(static_cast<std::uint8_t>(slog::Channel::kNavRx),
                                                 arrival_ns, data, n)) {
    ++record_drops_;
  }
  chain_->nav_datagram(data, n, arrival_ns, from, from_len);
}

void Daemon::on_frame(const LinkFrame& f, std::int64_t arrival_ns) {
  if (f.msgid == mavlink::kMsgIdTimesync && f.tc1 == 0) {
    // Someone asks our time: answer with the host clock (ns).
    send_control(sender_.encode_timesync(frame_.data(), frame_.size(), arrival_ns, f.ts1));
    return;
  }
  if (f.sysid != streams_.target_system() || f.compid != streams_.target_component()) return;
  switch (f.msgid) {
    case mavlink::kMsgIdHeartbeat:
      if (f.heartbeat_autopilot != mavlink::kMavAutopilotInvalid) streams_.on_heartbeat(arrival_ns);
      break;
    case mavlink::kMsgIdCommandAck:
      streams_.on_command_ack(f.ack_command, f.ack_result, arrival_ns);
      break;
    case mavlink::kMsgIdTimesync:
      timesync_.on_answer(f.tc1, f.ts1, arrival_ns);
      break;
    case mavlink::kMsgIdAttitude:
    case mavlink::kMsgIdAttitudeQuaternion:
    case mavlink::kMsgIdLocalPositionNed:
      streams_.on_message(f.msgid, f.time_boot_ms, arrival_ns);
      break;
    default: break;
  }
}

void Daemon::send_control(std::size_t frame_bytes) { send(frame_bytes); }

void Daemon::autopilot_cycle(std::int64_t now_ns) {
  drain_autopilot();
  if (autopilot_->counters().faults != autopilot_faults_seen_) {
    autopilot_faults_seen_ = autopilot_->counters().faults;
    log("autopilot link %s fault: %s; opening it again once a second", autopilot_->name().c_str(),
        autopilot_->last_fault().c_str());
    autopilot_was_streaming_ = false;
  }
  if (!autopilot_->is_open()) {
    const std::uint64_t faults = autopilot_->counters().faults;
    if (autopilot_->maintain(now_ns)) {
      log("autopilot link %s open again (%" PRIu64 " fault%s so far)", autopilot_->name().c_str(),
          faults, faults == 1 ? "" : "s");
      statustext(mavlink::kMavSeverityInfo, "slant: autopilot link back");
      streams_.link_restarted();
    }
    return;
  }
  // A reboot of the autopilot: its clock and its streams start over.
  if (streams_.reboots() != stream_reboots_seen_) {
    stream_reboots_seen_ = streams_.reboots();
    timesync_.reset();
    chain_->nav_decoder().clear_boot_offset();
    log("autopilot rebooted: asking for its streams and its time again");
  }
  if (timesync_.resets() != timesync_resets_seen_) {
    timesync_resets_seen_ = timesync_.resets();
    chain_->nav_decoder().clear_boot_offset();
  }
  if (!autopilot_->is_serial() && !autopilot_->has_peer()) return;  // nowhere to send yet
  mavlink::StreamRequester::Request r;
  if (streams_.next_request(now_ns, r)) {
    const std::array<float, 7> params{static_cast<float>(r.msgid), r.interval_us, 0, 0, 0, 0, 0};
    send_control(sender_.encode_command_long(frame_.data(), frame_.size(),
                                             streams_.target_system(),
                                             streams_.target_component(),
                                             mavlink::kMavCmdSetMessageInterval, 0, params));
  }
  if (timesync_.request_due(now_ns)) {
    const std::int64_t ts1 = timesync_.make_request(mavlink::monotonic_now_ns());
    send_control(sender_.encode_timesync(frame_.data(), frame_.size(), 0, ts1));
  }
  if (timesync_.has_offset()) chain_->nav_decoder().set_boot_offset(timesync_.offset_at(now_ns));
  const bool streaming = streams_.streaming(now_ns);
  if (streaming != autopilot_was_streaming_) {
    log("autopilot streams %s", streaming ? "arriving" : "stopped: asking again");
    autopilot_was_streaming_ = streaming;
  }
}

void Daemon::drain_nav(std::int64_t budget) {
  mavlink::Datagram dg;
  while (budget-- > 0 && nav_socket_.receive(datagram_.data(), datagram_.size(), dg)) {
    if (dg.truncated) ++nav_truncated_;
    if (recorder_ && !recorder_->loop_queue().push(static_cast<std::uint8_t>(slog::Channel::kNavRx),
                                                   dg.arrival_ns, datagram_.data(), dg.size)) {
      ++record_drops_;
    }
    if (check_nav_source_ && !from_nav_source(dg.from)) {
      ++nav_wrong_address_;  // recorded (it crossed the link), not used
      continue;
    }
    chain_->nav_datagram(datagram_.data(), dg.size, dg.arrival_ns,
                         reinterpret_cast<const sockaddr*>(&dg.from), dg.from_len);
  }
}

bool Daemon::from_nav_source(const sockaddr_storage& from) const {
  if (from.ss_family != nav_source_.ss_family) return false;
  if (from.ss_family == AF_INET) {
    const auto& a = reinterpret_cast<const sockaddr_in&>(from);
    const auto& b = reinterpret_cast<const sockaddr_in&>(nav_source_);
    return a.sin_addr.s_addr == b.sin_addr.s_addr &&
           (!check_nav_source_port_ || a.sin_port == b.sin_port);
  }
  if (from.ss_family == AF_INET6) {
    const auto& a = reinterpret_cast<const sockaddr_in6&>(from);
    const auto& b = reinterpret_cast<const sockaddr_in6&>(nav_source_);
    return std::memcmp(&a.sin6_addr, &b.sin6_addr, sizeof a.sin6_addr) == 0 &&
           (!check_nav_source_port_ || a.sin6_port == b.sin6_port);
  }
  return false;
}

void Daemon::take_events() {
  if (!scanner_) return;
  SpscRing<hokuyo::DriverEvent>& events = scanner_->events();
  for (std::size_t n = 0; n < ScannerLink::kEventQueue; ++n) {
    const hokuyo::DriverEvent* e = events.front();
    if (!e) break;
    ++events_seen_;  // (the scanner thread recorded it)
    switch (e->kind) {
      case hokuyo::DriverEvent::Kind::kFault: {
        ++faults_seen_[static_cast<std::size_t>(e->fault)];
        log("scanner fault (%s): %s", hokuyo::fault_name(e->fault), e->text);
        // Damaged scans on a link that streams on: "link noisy" says it, rate-limited.
        if (e->fault == hokuyo::DriverFault::kChecksumErrors) break;
        char text[51];
        std::snprintf(text, sizeof text, "slant: scanner %s", hokuyo::fault_name(e->fault));
        statustext(kSeverityError, text);
        break;
      }
      case hokuyo::DriverEvent::Kind::kStreaming:
        log("scanner streaming: %s", e->text);
        statustext(mavlink::kMavSeverityInfo, "slant: scanner streaming");
        break;
      case hokuyo::DriverEvent::Kind::kNote: log("scanner: %s", e->text); break;
    }
    events.pop();
  }
}

void Daemon::take_scans() {
  SpscRing<TimedScan>& scans = scanner_->scans();
  for (std::size_t n = 0; n < ScannerLink::kScanQueue; ++n) {
    const TimedScan* s = scans.front();
    if (!s) break;
    chain_->scan(s->scan, s->t_arrival_ns);  // calls on_scan()
    scans.pop();
  }
}

void Daemon::on_scan(const ScanResult& r, std::int64_t t_arrival_ns) {
  (void)t_arrival_ns;
  ++scans_this_cycle_;
  if (r.pose_status == PoseStatus::kOk) {
    last_pose_ = r.pose;
    last_pose_ns_ = r.t_ns;
    have_pose_ = true;
    gate_.update(r, config_.pipeline.gate_method);
  }
  ++height_status_[std::min(static_cast<std::size_t>(r.height.status), height_status_.size() - 1)];
  // Height only from fresh navigation, never a stale one dressed as valid, and
  // only with this scan's attitude: the distance sent is along its body z axis.
  if (r.height.valid()) {
    if (r.pose_status != PoseStatus::kNoAttitude && nav_fresh(monotonic_now_ns(), nullptr)) {
      const mavlink::DistanceSensor m =
          distance_sensor_message(r.height, r.pose.q_ned_body, r.t_ns, height_range_);
      send(sender_.encode_distance_sensor(frame_.data(), frame_.size(), m));
      ++distance_sensor_sent_;
    } else {
      ++heights_withheld_;
    }
  }
}

void Daemon::publish_obstacles(std::int64_t now_ns) {
  (void)now_ns;
  if (scans_this_cycle_ == 0 || !have_pose_) return;
  obstacle_distance_message(chain_->pipeline().boxes(), last_pose_, last_pose_ns_, sectors_,
                            obstacle_distance_);
  const mavlink::Protocol p = sender_.protocol();
  sender_.set_protocol(mavlink::Protocol::kV2);  // v2-only message
  send(sender_.encode_obstacle_distance(frame_.data(), frame_.size(), obstacle_distance_));
  sender_.set_protocol(p);
}

void Daemon::publish_boxes_and_gate(std::int64_t now_ns) {
  if (!have_pose_) return;
  const BoxMerger& boxes = chain_->pipeline().boxes();
  box_order_.clear();
  const Eigen::Vector2d p = last_pose_.p_ned.head<2>();
  for (int i = 0; i < boxes.size() && box_order_.size() < box_order_.capacity(); ++i) {
    box_order_.emplace_back((boxes[i].centroid().head<2>() - p).squaredNorm(), i);
  }
  const auto n = std::min<std::size_t>(box_order_.size(), kBoxesPerOutput);
  std::partial_sort(box_order_.begin(), box_order_.begin() + static_cast<std::ptrdiff_t>(n),
                    box_order_.end());
  const mavlink::Protocol proto = sender_.protocol();
  sender_.set_protocol(mavlink::Protocol::kV2);
  const std::int64_t since_scan =
      chain_->pipeline().result().scan_index -
      static_cast<std::int64_t>(config_.realtime.rate_hz / kBoxOutputHz);
  for (std::size_t k = 0; k < n; ++k) {
    const Box& b = boxes[box_order_[k].second];
    std::uint8_t flags = 0;
    if (b.first_scan > since_scan) flags |= mavlink::kBoxNew;
    if (gate_.has_gate() && (b.id == gate_.left_id() || b.id == gate_.right_id())) {
      flags |= mavlink::kBoxGatePillar;
    }
    const mavlink::ObstacleBox m =
        box_message(b, now_ns, static_cast<std::uint16_t>(n), flags);
    send(sender_.encode_obstacle_box(frame_.data(), frame_.size(), m));
  }
  // A gate while there is one, and once "none" when it is gone.
  if (gate_.has_gate() || gate_reported_) {
    const mavlink::Gate g = gate_.message(boxes);
    send(sender_.encode_gate(frame_.data(), frame_.size(), g));
    gate_reported_ = gate_.has_gate();
  }
  sender_.set_protocol(proto);
}

void Daemon::publish_health(std::int64_t now_ns) {
  const Status& s = status_;
  mavlink::Heartbeat hb;
  hb.type = mavlink::kMavTypeOnboardController;
  hb.autopilot = mavlink::kMavAutopilotInvalid;
  hb.system_status = (s.scanner == mavlink::ScannerState::kStreaming && s.nav_ok)
                         ? mavlink::kMavStateActive
                         : kMavStateCritical;
  send(sender_.encode_heartbeat(frame_.data(), frame_.size(), hb));

  mavlink::Health h;
  h.time_usec = boot_us(now_ns);
  h.cycle_time_last_us = static_cast<std::uint32_t>(s.cycle_last_ns / 1000);
  h.cycle_time_worst_us = static_cast<std::uint32_t>(s.cycle_worst_ns / 1000);
  h.deadline_misses = static_cast<std::uint32_t>(s.missed_deadlines);
  h.scans_processed = static_cast<std::uint32_t>(s.scans_processed);
  h.scans_dropped = static_cast<std::uint32_t>(s.drops.total());
  h.nav_age_ms = s.nav_age_ms < 0 ? UINT32_MAX
                                  : static_cast<std::uint32_t>(std::min<std::int64_t>(
                                        s.nav_age_ms, UINT32_MAX - 1));
  h.boxes = static_cast<std::uint16_t>(std::min(s.boxes, 65535));
  h.scanner_state = s.scanner;
  h.flags = static_cast<std::uint8_t>((s.height_valid ? mavlink::kHealthHeightValid : 0) |
                                      (s.nav_ok ? mavlink::kHealthNavOk : 0) |
                                      (s.scanner == mavlink::ScannerState::kStreaming
                                           ? mavlink::kHealthScannerOk
                                           : 0) |
                                      (recorder_ && !recorder_->open_failed()
                                           ? mavlink::kHealthRecording
                                           : 0));
  h.height_m = s.height_valid ? static_cast<float>(s.height_m)
                              : std::numeric_limits<float>::quiet_NaN();
  const mavlink::Protocol proto = sender_.protocol();
  sender_.set_protocol(mavlink::Protocol::kV2);
  send(sender_.encode_health(frame_.data(), frame_.size(), h));
  sender_.set_protocol(proto);
}

void Daemon::update_status(std::int64_t now_ns) {
  Status& s = status_;
  s.t_ns = now_ns;
  s.uptime_s = static_cast<double>(now_ns - start_ns_) * 1e-9;
  std::int64_t age = -1;
  s.nav_ok = nav_fresh(now_ns, &age);
  s.nav_age_ms = age < 0 ? -1 : age / 1'000'000;
  s.scanner = scanner_->state(now_ns, period_ns_);
  const ScanResult& r = chain_->pipeline().result();
  const ScannerCounters& sc = scanner_->counters();
  const bool recent_scan =
      now_ns - sc.last_scan_ns.load(std::memory_order_relaxed) <= 3 * period_ns_;
  s.height_valid = r.height.valid() && s.nav_ok && recent_scan;
  s.height_m = r.height.height_m;
  s.height_sigma_m = r.height.sigma_m;
  s.boxes = chain_->pipeline().boxes().size();
  s.gate_state = gate_.state();
  if (gate_.has_gate()) {
    s.gate_n = gate_.center_ned().x();
    s.gate_e = gate_.center_ned().y();
    s.gate_width_m = gate_.width_m();
    s.gate_hits = gate_.hits();
  }
  s.cycles = schedule_.cycles();
  s.missed_deadlines = schedule_.missed_deadlines();
  s.late_cycles = schedule_.late_cycles();
  s.cycle_last_ns = cycle_.last_ns();
  s.cycle_worst_ns = cycle_.max_ns();
  s.cycle_cpu_worst_ns = cycle_cpu_.max_ns();
  s.cycle_cpu_mean_ns = static_cast<std::int64_t>(cycle_cpu_.mean_ns());
  s.cycle_cpu_p99_ns = cycle_cpu_.quantile_ns(0.99);
  s.wake_p50_ns = wake_.quantile_ns(0.5);
  s.wake_p99_ns = wake_.quantile_ns(0.99);
  s.wake_max_ns = wake_.max_ns();
  const ChainCounters& cc = chain_->counters();
  s.scans_per_s = cc.scans_processed - scans_at_last_second_;
  scans_at_last_second_ = cc.scans_processed;
  s.scans_processed = cc.scans_processed;
  s.drops.damaged = sc.scans_damaged.load(std::memory_order_relaxed);
  s.drops.queue_full = sc.scans_queue_full.load(std::memory_order_relaxed);
  s.drops.no_navigation = cc.scans_without_nav;
  s.scanner_restarts = sc.restarts.load(std::memory_order_relaxed);
  s.link_frames_damaged = sc.frames_damaged.load(std::memory_order_relaxed);
  s.link_replies_damaged = sc.replies_damaged.load(std::memory_order_relaxed);
  s.link_command_retries = sc.command_retries.load(std::memory_order_relaxed);
  {
    // The share of damaged frames over the last seconds (the ring holds one
    // sample a second; the oldest is the window's start).
    const std::size_t n = noise_ring_.size();
    const std::pair<std::uint64_t, std::uint64_t> now{
        sc.scans_delivered.load(std::memory_order_relaxed), s.link_frames_damaged};
    noise_ring_[noise_seconds_ % n] = now;
    ++noise_seconds_;
    const auto& first = noise_ring_[noise_seconds_ >= n ? noise_seconds_ % n : 0];
    const std::uint64_t ok = now.first - first.first;
    const std::uint64_t bad = now.second - first.second;
    s.link_damaged_pct =
        ok + bad > 0 ? 100.0 * static_cast<double>(bad) / static_cast<double>(ok + bad) : -1.0;
    s.link_noisy = bad >= 3 && s.link_damaged_pct >= 1.0;
  }
  const mavlink::NavCounters& nc = chain_->nav_decoder().counters();
  s.nav_datagrams = nc.datagrams;
  s.nav_samples = cc.nav_samples;
  s.nav_dropped = nc.dropped;
  s.nav_truncated = nav_truncated_;
  s.nav_wrong_address = nav_wrong_address_;
  s.out_messages = out_messages_;
  s.out_send_errors = out_send_errors_;
  s.distance_sensor_sent = distance_sensor_sent_;
  s.height_status = height_status_;
  s.heights_withheld = heights_withheld_;
  s.record_drops = record_drops_ + sc.record_drops.load(std::memory_order_relaxed);
  s.records_written = recorder_ ? recorder_->counters().written.load() : 0;
  s.log_lines_lost = log_lost_.load(std::memory_order_relaxed);
  if (autopilot_) {
    s.autopilot_link = true;
    s.autopilot_open = autopilot_->is_open();
    s.autopilot_seen = streams_.autopilot_seen();
    s.autopilot_streaming = streams_.streaming(now_ns);
    s.timesync_valid = timesync_.has_offset();
    s.timesync_offset_ms = static_cast<double>(timesync_.offset_at(now_ns)) * 1e-6;
    s.timesync_spread_ms = static_cast<double>(timesync_.spread_ns()) * 1e-6;
    s.timesync_rtt_ms = static_cast<double>(timesync_.rtt_ns()) * 1e-6;
    s.timesync_drift_ppm = timesync_.drift_ppm();
    s.timesync_answers = timesync_.answers();
    s.stream_requests = streams_.requests();
    s.stream_acks = streams_.acks();
    s.autopilot_reboots = streams_.reboots();
    s.attitude_msgid = streams_.stream(0).msgid;
    s.autopilot = autopilot_->counters();
    char line[200];
    std::snprintf(line, sizeof line,
                  "autopilot: timesync %s offset %.3f ms spread %.3f ms rtt %.3f ms drift %.1f ppm;"
                  " streams %s, %" PRIu64 " requests, %" PRIu64 " acks, %" PRIu64 " reboots",
                  s.timesync_valid ? "ok" : "none", s.timesync_offset_ms, s.timesync_spread_ms,
                  s.timesync_rtt_ms, s.timesync_drift_ppm,
                  s.autopilot_streaming ? "arriving" : "missing", s.stream_requests,
                  s.stream_acks, s.autopilot_reboots);
    record_event(now_ns, line);
  }
  // update_status runs on the loop thread once a second: its first call is
  // the end of the warm-up.
  const std::int64_t faults = thread_page_faults();
  if (loop_faults_when_warm_ < 0) loop_faults_when_warm_ = faults;
  else s.loop_page_faults = faults - loop_faults_when_warm_;
  // Hand a copy to the printer; if it holds the lock right now, next second.
  if (status_mutex_.try_lock()) {
    shared_status_ = s;
    status_mutex_.unlock();
    status_fresh_.store(true, std::memory_order_release);
  }
}

Status Daemon::status_copy() const {
  std::lock_guard<std::mutex> lock(status_mutex_);
  return shared_status_;
}

void Daemon::send(std::size_t frame_bytes) {
  if (frame_bytes == 0) return;
  const std::int64_t t = monotonic_now_ns();
  if (copy_out_) out_socket_.send_to(frame_.data(), frame_bytes, out_to_);
  if (autopilot_ ? autopilot_->send(frame_.data(), frame_bytes)
                 : out_socket_.send_to(frame_.data(), frame_bytes, out_to_)) {
    ++out_messages_;
  } else {
    ++out_send_errors_;
  }
  if (recorder_ && !recorder_->loop_queue().push(static_cast<std::uint8_t>(slog::Channel::kOutTx),
                                                 t, frame_.data(), frame_bytes)) {
    ++record_drops_;
  }
}

void Daemon::statustext(std::uint8_t severity, const char* text) {
  send(sender_.encode_statustext(frame_.data(), frame_.size(), severity, text));
}

void Daemon::log(const char* fmt, ...) {
  LogLine* slot = log_.begin_push();
  if (!slot) {
    log_lost_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(slot->text, sizeof slot->text, fmt, args);
  va_end(args);
  log_.commit_push();
}

void Daemon::record_event(std::int64_t t_ns, const char* text) {
  if (!recorder_) return;
  if (!recorder_->loop_queue().push(static_cast<std::uint8_t>(slog::Channel::kEvent), t_ns, text,
                                    std::strlen(text))) {
    ++record_drops_;
  }
}

void Daemon::housekeeping() {
  std::int64_t next_watchdog = monotonic_now_ns() + 1'000'000'000;
  while (true) {
    const bool stopping = housekeeping_stop_.load();
    while (const LogLine* line = log_.front()) {
      std::fprintf(stderr, "slantd: %s\n", line->text);
      log_.pop();
    }
    if (status_fresh_.exchange(false, std::memory_order_acq_rel) && options_.print_status &&
        !stopping) {
      const Status s = status_copy();
      char height[48];
      if (s.height_valid) {
        std::snprintf(height, sizeof height, "%.2f m", s.height_m);
      } else {
        std::snprintf(height, sizeof height, "invalid");
      }
      char nav[40];
      if (s.nav_age_ms < 0) {
        std::snprintf(nav, sizeof nav, "none");
      } else {
        std::snprintf(nav, sizeof nav, "%s %" PRId64 " ms", s.nav_ok ? "ok" : "STALE",
                      s.nav_age_ms);
      }
      char gate[96];
      if (s.gate_state != mavlink::GateState::kNone) {
        std::snprintf(gate, sizeof gate, "%s (%.2f, %.2f) %.2f m %d hits",
                      gate_state_name(s.gate_state), s.gate_n, s.gate_e, s.gate_width_m,
                      s.gate_hits);
      } else {
        std::snprintf(gate, sizeof gate, "none");
      }
      char drops[96] = "";
      if (s.drops.total() > 0) {
        std::snprintf(drops, sizeof drops,
                      " (dropped %" PRIu64 ": %" PRIu64 " damaged, %" PRIu64 " queue full, %" PRIu64
                      " no nav)",
                      s.drops.total(), s.drops.damaged, s.drops.queue_full, s.drops.no_navigation);
      }
      char autopilot[160] = "";
      if (s.autopilot_link) {
        char sync[96];
        if (s.timesync_valid) {
          std::snprintf(sync, sizeof sync, "offset %.3f ms spread %.3f ms rtt %.2f ms",
                        s.timesync_offset_ms, s.timesync_spread_ms, s.timesync_rtt_ms);
        } else {
          std::snprintf(sync, sizeof sync, "no timesync");
        }
        std::snprintf(autopilot, sizeof autopilot, " | autopilot %s, streams %s, %s",
                      !s.autopilot_open ? "DOWN" : (s.autopilot_seen ? "up" : "silent"),
                      s.autopilot_streaming ? "arriving" : "missing", sync);
      }
      char noise[64] = "";
      if (s.link_noisy) {
        std::snprintf(noise, sizeof noise, " | link noisy: %.0f %% of scans damaged",
                      s.link_damaged_pct);
      }
      std::printf("slantd: t=%.1f s | height %s | nav %s | scanner %s %" PRIu64
                  "/s, %" PRIu64 " scans%s%s | boxes %d | gate %s | cycles %" PRIu64
                  " missed %" PRIu64
                  " | cycle %.2f ms worst %.2f ms | wake p99 %.3f ms max %.3f ms%s\n",
                  s.uptime_s, height, nav, scanner_state_name(s.scanner), s.scans_per_s,
                  s.scans_processed, drops, noise, s.boxes, gate, s.cycles, s.missed_deadlines,
                  ms(s.cycle_last_ns), ms(s.cycle_worst_ns), ms(s.wake_p99_ns), ms(s.wake_max_ns),
                  autopilot);
      std::fflush(stdout);
    }
    if (stopping) break;
    const std::int64_t now = monotonic_now_ns();
    if (watchdog_ && now >= next_watchdog) {
      next_watchdog = now + 1'000'000'000;
      const std::string problem = watchdog_();
      if (!problem.empty()) std::fprintf(stderr, "slantd: %s\n", problem.c_str());
    }
    const timespec pause{0, 50'000'000};
    ::nanosleep(&pause, nullptr);
  }
}

std::string Daemon::summary() const {
  const Status& s = status_;
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(3);
  o << "slantd: summary: " << s.cycles << " cycles in " << std::setprecision(1) << s.uptime_s
    << " s, " << s.missed_deadlines << " deadline misses (" << s.late_cycles
    << " late cycles), worst cycle " << std::setprecision(3) << ms(s.cycle_worst_ns)
    << " ms (CPU: mean " << ms(s.cycle_cpu_mean_ns) << " ms, p99 " << ms(s.cycle_cpu_p99_ns)
    << " ms, worst " << ms(s.cycle_cpu_worst_ns) << " ms); wake-up latency median "
    << ms(s.wake_p50_ns) << " ms, p99 " << ms(s.wake_p99_ns)
    << " ms, max " << ms(s.wake_max_ns) << " ms\n";
  const ResidentMemory memory = resident_memory();
  o << "slantd: memory: loop page faults after the first second "
    << (s.loop_page_faults < 0 ? std::string("(not measured: ran < 1 s)")
                               : std::to_string(s.loop_page_faults))
    << "; resident " << std::setprecision(1) << memory.now_kib / 1024.0 << " MiB, peak "
    << memory.peak_kib / 1024.0 << " MiB\n" << std::setprecision(3);
  o << "slantd: scans: " << s.scans_processed << " processed, " << s.drops.total()
    << " dropped (" << s.drops.damaged << " damaged, " << s.drops.queue_full << " queue full, "
    << s.drops.no_navigation << " without navigation); scanner restarts " << s.scanner_restarts
    << "\n";
  o << "slantd: scanner link: " << s.link_frames_damaged << " damaged frames, "
    << s.link_replies_damaged << " damaged answers, " << s.link_command_retries
    << " commands sent again\n";
  o << "slantd: heights: " << s.height_status[0] << " valid";
  for (std::size_t i = 1; i < s.height_status.size(); ++i) {
    if (s.height_status[i] == 0) continue;
    o << ", " << s.height_status[i] << " " << to_string(static_cast<HeightStatus>(i));
  }
  o << "; " << s.heights_withheld << " valid ones withheld (navigation stale)\n";
  o << "slantd: navigation: " << s.nav_datagrams << " datagrams, " << s.nav_samples
    << " samples; dropped:";
  for (std::size_t i = 0; i < s.nav_dropped.size(); ++i) {
    o << (i ? ", " : " ") << mavlink::to_string(static_cast<mavlink::NavDrop>(i)) << " "
      << s.nav_dropped[i];
  }
  o << "; from another address " << s.nav_wrong_address << "; truncated " << s.nav_truncated
    << "\n";
  if (s.autopilot_link) {
    const AutopilotLinkCounters& a = s.autopilot;
    o << "slantd: autopilot link: " << a.rx_frames << " frames in (" << a.rx_bad << " damaged), "
      << a.tx_frames << " out, " << a.tx_dropped << " not sent; " << a.faults << " faults, "
      << a.reopens << " reopened; stream requests " << s.stream_requests << ", acks "
      << s.stream_acks << ", attitude as message " << s.attitude_msgid << ", reboots "
      << s.autopilot_reboots << "; timesync " << s.timesync_answers << " answers, offset "
      << std::setprecision(3) << s.timesync_offset_ms << " ms, spread " << s.timesync_spread_ms
      << " ms, rtt " << s.timesync_rtt_ms << " ms, drift " << std::setprecision(1)
      << s.timesync_drift_ppm << " ppm\n" << std::setprecision(3);
  }
  o << "slantd: output: " << s.out_messages << " messages (" << s.distance_sensor_sent
    << " DISTANCE_SENSOR), " << s.out_send_errors << " send errors";
  if (recorder_) {
    o << "; recording " << recorder_->path() << ": " << s.records_written << " records, "
      << s.record_drops << " dropped";
  }
  o << "\n";
  return o.str();
}

}  // namespace slant::daemon
