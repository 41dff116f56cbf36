#pragma once
// The `.slog` recording format, version 1 (specs/slog.md): constants shared by
// the writer and the reader. All integers on disk are little-endian.
#include <cstddef>
#include <cstdint>

namespace slant::slog {

// What crossed which link. The numbers are the on-disk channel byte.
enum class Channel : std::uint8_t {
  kScannerRx = 1,  // bytes read from the scanner, exactly as read
  kScannerTx = 2,  // bytes written to the scanner (commands)
  kNavRx = 3,      // one UDP datagram received on the navigation link
  kOutTx = 4,      // one UDP datagram sent on the output link
  kEvent = 5,      // one event as a UTF-8 line
};

// True for the channels version 1 defines. A reader still delivers records of
// other channels (their crc holds; a newer writer may have made them).
constexpr bool is_known(Channel channel) {
  return static_cast<std::uint8_t>(channel) >= 1 && static_cast<std::uint8_t>(channel) <= 5;
}
const char* to_string(Channel channel);

inline constexpr char kFileMagic[8] = {'S', 'L', 'A', 'N', 'T', 'L', 'O', 'G'};
inline constexpr char kRecordSync[4] = {'R', 'E', 'C', '1'};
inline constexpr std::uint16_t kVersion = 1;

// magic 8 + version 2 + flags 2 + meta_len 4, then meta text, then crc 4.
inline constexpr std::size_t kFileHeaderFixedBytes = 16;
// sync 4 + channel 1 + reserved 3 + t_ns 8 + len 4, then payload, then crc 4.
inline constexpr std::size_t kRecordHeaderBytes = 20;
inline constexpr std::size_t kRecordCrcBytes = 4;
inline constexpr std::size_t kRecordOverheadBytes = kRecordHeaderBytes + kRecordCrcBytes;
// The record crc covers the header from the channel byte on (not the sync).
inline constexpr std::size_t kRecordCrcStart = 4;

inline constexpr std::uint32_t kMaxPayloadBytes = 16u * 1024u * 1024u;  // "at most 16 MiB"
// The spec sets no limit on the meta text; one this large is damage, not meta.
inline constexpr std::uint32_t kMaxMetaBytes = 1u * 1024u * 1024u;

// zlib crc32 (IEEE 802.3), continuing from `crc` (0 to start).
std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t crc = 0);

}  // namespace slant::slog
