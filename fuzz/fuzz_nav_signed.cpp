// libFuzzer: the MAVLink navigation input with signing required, beyond the
// signature check. Random bytes never carry a valid 48-bit signature, so this
// target builds its frames: the input describes them and the generated MAVLink
// code (mavlink_finalize_message_buffer with signing on) packs and signs them
// with the decoder's key, so the fuzzer reaches the stream table, the replay
// check and the message decoding behind them. Some frames are deliberately
// wrong: another key, unsigned, MAVLink 1, replayed, one byte flipped.
//
// Input, repeated: 8 bytes of frame description, then the payload bytes
//   [0] flags: bit 0 ends the datagram here, bit 1 wrong key, bit 2 unsigned,
//       bit 3 MAVLink 1, bit 4 timestamp steps back instead of forward,
//       bit 5 flips one byte of the packed frame, bit 6 the timestamp step
//       is in units of 256 (up to 168 s: past the one-minute limit)
//   [1] message: < 128 one of the navigation messages (ATTITUDE,
//       ATTITUDE_QUATERNION, LOCAL_POSITION_NED, HEARTBEAT, TIMESYNC), else any
//       message of the dialect
//   [2] sysid, [3] compid (< 192: the configured source 1/1), [4] link id,
//   [5..6] timestamp step (10 us units), [7] payload length
//
// Checks, besides those of fuzz_nav_decoder: exactly the frames the MAVLink 2
// signing rules accept pass (right key, newer timestamp than the last of their
// (sysid, compid, link id) stream, a new stream not over a minute behind, at
// most 16 streams); all others are dropped as kSignature, none get through.
// After a flipped byte the parser may resynchronise anywhere, so from there on
// only the checks of every sample and count hold.
#include <slant/mavlink.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "nav_batch_check.hpp"
#include "slant/mavlink/nav_decoder.hpp"

namespace {

constexpr std::array<std::uint8_t, 32> make_key(std::uint8_t seed) {
  std::array<std::uint8_t, 32> k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(i * 7 + seed);
  return k;
}
constexpr std::array<std::uint8_t, 32> kKey = make_key(1);  // the seeds' key (make_seeds.cpp)
constexpr std::array<std::uint8_t, 32> kWrongKey = make_key(2);

const mavlink_msg_entry_t kEntries[] = MAVLINK_MESSAGE_CRCS;
constexpr std::size_t kEntryCount = sizeof kEntries / sizeof kEntries[0];
constexpr std::array<std::uint32_t, 5> kNavMessages = {
    MAVLINK_MSG_ID_ATTITUDE, MAVLINK_MSG_ID_ATTITUDE_QUATERNION, MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    MAVLINK_MSG_ID_HEARTBEAT, MAVLINK_MSG_ID_TIMESYNC};

const mavlink_msg_entry_t* entry_for(std::uint8_t selector) {
  if (selector < 128) return mavlink_get_msg_entry(kNavMessages[selector % kNavMessages.size()]);
  return &kEntries[selector % kEntryCount];
}

// What the MAVLink 2 signing rules say about each frame (the reference the
// decoder is held to).
struct SigningModel {
  struct Stream {
    std::uint8_t sysid, compid, link;
    std::uint64_t last;
  };
  std::array<Stream, MAVLINK_MAX_SIGNING_STREAMS> streams{};
  std::size_t count = 0;
  std::uint64_t clock = 0;  // the newest accepted timestamp
  bool accept(std::uint8_t sysid, std::uint8_t compid, std::uint8_t link, std::uint64_t ts) {
    for (std::size_t i = 0; i < count; ++i) {
      Stream& s = streams[i];
      if (s.sysid == sysid && s.compid == compid && s.link == link) {
        if (ts <= s.last) return false;
        s.last = ts;
        if (ts > clock) clock = ts;
        return true;
      }
    }
    if (count == streams.size()) return false;
    if (ts + MAVLINK_SIGNING_TIMESTAMP_LIMIT * 100000ULL < clock) return false;
    streams[count++] = {sysid, compid, link, ts};
    if (ts > clock) clock = ts;
    return true;
  }
};


}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using slant::mavlink::NavDrop;
  static const slant::mavlink::NavDecoderConfig config = [] {
    slant::mavlink::NavDecoderConfig c;
    c.signing_key = kKey;
    return c;
  }();
  slant::mavlink::NavDecoder decoder(config);  // fresh: the model starts with it
  SigningModel model;
  std::array<std::uint8_t, 2048> datagram{};
  std::size_t datagram_len = 0;
  std::uint64_t expected_ok = 0;      // frames the rules accept so far
  std::uint64_t expected_refused = 0;  // frames they refuse
  bool exact = true;                   // no byte flipped yet: the model holds exactly
  std::uint64_t timestamp = 1'000'000;  // 10 s after the signing epoch
  std::uint8_t seq = 0;
  std::int64_t t_ns = 1'000'000'000;
  slant::mavlink::NavBatch batch;

  auto flush = [&] {
    if (datagram_len == 0) return;
    t_ns += 20'000'000;
    const std::uint64_t before = decoder.counters().datagrams;
    const int n = decoder.feed(datagram.data(), datagram_len, t_ns, batch);
    if (n != batch.attitude_count + batch.position_count) std::abort();
    if (decoder.counters().datagrams != before + 1) std::abort();
    check_nav_batch(batch, decoder.config());
    if (exact && (decoder.counters().frames_ok != expected_ok ||
                  decoder.counters().drops(NavDrop::kSignature) != expected_refused)) {
      std::abort();
    }
    datagram_len = 0;
  };

  std::size_t at = 0;
  while (at + 8 <= size) {
    const std::uint8_t* d = data + at;
    at += 8;
    const std::uint8_t flags = d[0];
    const mavlink_msg_entry_t* entry = entry_for(d[1]);
    const std::uint8_t sysid = d[2] < 192 ? 1 : d[2];
    const std::uint8_t compid = d[3] < 192 ? 1 : d[3];
    const std::uint8_t link = d[4];
    const std::uint64_t step = (std::uint64_t{d[5]} | std::uint64_t{d[6]} << 8) << (flags & 64 ? 8 : 0);
    const bool wrong_key = flags & 2, unsigned_frame = flags & 4;
    const bool v1 = (flags & 8) && entry->msgid < 256;  // MAVLink 1 has 8-bit ids
    const bool back = flags & 16, flip = flags & 32;
    timestamp = back ? (timestamp > step ? timestamp - step : 0) : timestamp + step;

    mavlink_message_t msg{};
    msg.msgid = entry->msgid;
    const std::size_t len = std::min<std::size_t>({d[7], entry->max_msg_len, size - at});
    std::memcpy(_MAV_PAYLOAD_NON_CONST(&msg), data + at, len);
    at += len;
    mavlink_status_t status{};
    mavlink_signing_t signing{};
    status.current_tx_seq = seq++;
    if (v1) status.flags |= MAVLINK_STATUS_FLAG_OUT_MAVLINK1;
    if (!unsigned_frame) {
      signing.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
      signing.link_id = link;
      signing.timestamp = timestamp;
      const auto& key = wrong_key ? kWrongKey : kKey;
      std::memcpy(signing.secret_key, key.data(), key.size());
      status.signing = &signing;
    }
    mavlink_finalize_message_buffer(&msg, sysid, compid, &status, entry->min_msg_len,
                                    entry->max_msg_len, entry->crc_extra);
    std::array<std::uint8_t, MAVLINK_MAX_PACKET_LEN> frame{};
    const std::uint16_t n = mavlink_msg_to_send_buffer(frame.data(), &msg);
    if (flip && n > 0) {
      frame[(std::size_t{d[5]} * 7 + d[6]) % n] ^= static_cast<std::uint8_t>(1u << (d[6] % 8));
      exact = false;
    }
    if (datagram_len + n > datagram.size()) flush();
    std::memcpy(datagram.data() + datagram_len, frame.data(), n);
    datagram_len += n;
    if (exact) {
      const bool good = !wrong_key && !unsigned_frame && !v1;
      if (good && model.accept(sysid, compid, link, timestamp)) {
        ++expected_ok;
      } else {
        ++expected_refused;
      }
    }
    if (flags & 1) flush();
  }
  flush();
  return 0;
}
