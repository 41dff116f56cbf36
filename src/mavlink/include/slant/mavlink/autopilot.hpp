#pragma once
// What a companion computer does on its link to an autopilot, apart from the
// navigation itself: keep the streams it needs coming (StreamRequester) and
// learn the autopilot's boot clock in host time (TimeSync). Plain logic on
// host times [ns] and decoded fields: the caller owns the link, encodes the
// requests these classes ask for and hands over what arrives. Fixed memory.
#include <array>
#include <cstdint>

namespace slant::mavlink {

inline constexpr std::uint16_t kMavCmdSetMessageInterval = 511;
inline constexpr std::uint32_t kMsgIdCommandAck = 77;
inline constexpr std::uint32_t kMsgIdTimesync = 111;
inline constexpr std::uint8_t kMavResultAccepted = 0;

// MAVLink TIMESYNC as the asker: every request carries the host time ts1; the
// answer echoes it and carries the autopilot's clock tc1 [ns since its boot].
// One round trip gives an offset sample o = (ts1 + t_rx) / 2 − tc1 (host time
// of the autopilot's boot, if the way there and back take as long) and the
// round-trip time t_rx − ts1. As with the scanner's TM clock, the samples of
// the quickest round trips are the truest: over a window of the last kWindow
// answers, the quicker half of its older and of its newer half are fitted
// with a line o(t) (offset and drift), and its residuals give the spread. An answer whose tc1 runs
// backwards is a reboot of the autopilot: the window restarts.
class TimeSync {
 public:
  static constexpr int kWindow = 32;

  struct Sample {
    std::int64_t t_ns = 0;       // host time the answer arrived
    std::int64_t offset_ns = 0;  // host − autopilot clock
    std::int64_t rtt_ns = 0;
  };

  // Whether a request is due at host time now_ns (fast until the first
  // kWindow / 4 answers are in, then once per `interval_ns`).
  bool request_due(std::int64_t now_ns) const;
  // The ts1 to send now (host clock); remembers that it was sent.
  std::int64_t make_request(std::int64_t now_ns);
  // A TIMESYNC answer (tc1 != 0) that arrived at now_ns. Returns false when
  // it answers no request of ours (another asker's, or a stale one).
  bool on_answer(std::int64_t tc1_ns, std::int64_t ts1_ns, std::int64_t now_ns);
  void reset();

  bool has_offset() const { return fit_samples_ > 0; }
  // Host time of the autopilot's boot, at host time t_ns (drift applied).
  std::int64_t offset_at(std::int64_t t_ns) const;
  double drift_ppm() const { return drift_ * 1e6; }
  std::int64_t spread_ns() const { return spread_ns_; }     // RMS residual of the fit
  std::int64_t rtt_ns() const { return rtt_ns_; }           // median round trip of the window
  std::int64_t rtt_min_ns() const { return rtt_min_ns_; }
  std::uint64_t answers() const { return answers_; }
  std::uint64_t requests() const { return requests_; }
  std::uint64_t resets() const { return resets_; }
  std::int64_t interval_ns = 1'000'000'000;
  std::int64_t fast_interval_ns = 100'000'000;

 private:
  void fit();
  std::array<Sample, kWindow> window_{};
  int count_ = 0, next_ = 0;
  std::array<std::int64_t, 8> pending_{};  // ts1 of requests not yet answered
  int pending_next_ = 0;
  std::int64_t last_request_ns_ = 0;
  bool requested_ = false;
  std::int64_t last_tc1_ = 0;
  int fit_samples_ = 0;
  std::int64_t t_ref_ = 0;
  double offset_ref_ = 0.0;  // [ns] at t_ref_
  double drift_ = 0.0;       // ns of offset per ns of host time
  std::int64_t spread_ns_ = 0;
  std::int64_t rtt_ns_ = 0, rtt_min_ns_ = 0;
  std::uint64_t answers_ = 0, requests_ = 0, resets_ = 0;
};

// MAV_CMD_SET_MESSAGE_INTERVAL for the streams the navigation needs, asked
// until each one arrives, and again when it stops or the autopilot reboots
// (its HEARTBEAT comes back after a silence, or its time_boot_ms runs
// backwards). ArduPilot answers with COMMAND_ACK; some autopilots just start
// the stream: arrival is what counts. A stream refused (COMMAND_ACK with a
// result other than ACCEPTED) for the quaternion falls back to ATTITUDE.
class StreamRequester {
 public:
  static constexpr int kStreams = 2;  // [0] attitude, [1] position
  struct Stream {
    std::uint32_t msgid = 0;
    std::int64_t last_seen_ns = -1;
    std::int64_t last_request_ns = -1;
    std::uint64_t requests = 0;
    std::uint64_t seen = 0;
    bool acked = false;  // ACCEPTED since the last request
    int refused = 0;
  };
  // A request to send: SET_MESSAGE_INTERVAL(msgid, interval_us).
  struct Request {
    std::uint32_t msgid = 0;
    float interval_us = 0.0f;
  };

  explicit StreamRequester(double rate_hz = 50.0, std::uint8_t target_system = 1,
                           std::uint8_t target_component = 1);

  // The next request due at now_ns, if any (at most one stream per call).
  bool next_request(std::int64_t now_ns, Request& out);
  // From the autopilot (target system/component).
  void on_heartbeat(std::int64_t now_ns);
  void on_message(std::uint32_t msgid, std::uint32_t time_boot_ms, std::int64_t now_ns);
  void on_command_ack(std::uint16_t command, std::uint8_t result, std::int64_t now_ns);
  // Our side of the link was down (a serial port reopened): the silence of
  // the autopilot's HEARTBEAT meanwhile says nothing of a reboot.
  void link_restarted() { last_heartbeat_ns_ = -1; }

  // All streams arriving (each seen within the last stale_ns).
  bool streaming(std::int64_t now_ns) const;
  const Stream& stream(int i) const { return streams_[static_cast<std::size_t>(i)]; }
  std::uint64_t reboots() const { return reboots_; }
  std::uint64_t requests() const { return streams_[0].requests + streams_[1].requests; }
  std::uint64_t acks() const { return acks_; }
  std::uint8_t target_system() const { return target_system_; }
  std::uint8_t target_component() const { return target_component_; }
  bool autopilot_seen() const { return last_heartbeat_ns_ >= 0; }

  std::int64_t retry_ns = 1'000'000'000;          // no answer, no stream: ask again
  std::int64_t acked_retry_ns = 3'000'000'000;    // accepted but not arriving
  std::int64_t stale_ns = 1'000'000'000;          // a stream silent this long has stopped
  std::int64_t heartbeat_silence_ns = 3'000'000'000;  // then a heartbeat again: rebooted

 private:
  void rebooted();
  float interval_us_;
  std::uint8_t target_system_, target_component_;
  std::array<Stream, kStreams> streams_{};
  std::int64_t last_heartbeat_ns_ = -1;
  std::uint32_t last_boot_ms_ = 0;
  bool boot_ms_seen_ = false;
  std::uint64_t reboots_ = 0;
  std::uint64_t acks_ = 0;
};

}  // namespace slant::mavlink
