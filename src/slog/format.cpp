#include "slant/slog/format.hpp"

#include <zlib.h>

namespace slant::slog {

const char* to_string(Channel channel) {
  switch (channel) {
    case Channel::kScannerRx: return "scanner_rx";
    case Channel::kScannerTx: return "scanner_tx";
    case Channel::kNavRx: return "nav_rx";
    case Channel::kOutTx: return "out_tx";
    case Channel::kEvent: return "event";
  }
  return "unknown";
}

std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t crc) {
  return static_cast<std::uint32_t>(
      ::crc32_z(crc, static_cast<const Bytef*>(data), static_cast<z_size_t>(size)));
}

}  // namespace slant::slog
