// libFuzzer: the SCIP 2.0 stream parser on arbitrary scanner bytes, fed in
// pieces whose sizes come from the input itself (a USB read can end anywhere).
// Checks what the parser promises: delivered scans fit their fixed buffers and
// agree with their echo, counters add up, and it never reads past its input.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "slant/hokuyo/parser.hpp"

namespace {

class CheckingListener : public slant::hokuyo::ScipListener {
 public:
  void on_scan(const slant::Scan& scan, const slant::hokuyo::ScipReplyInfo& info) override {
    if (scan.count < 0 || scan.count > slant::kMaxSteps) std::abort();
    if (scan.first_step < 0 || scan.last_step < scan.first_step) std::abort();
    if (!info.ok()) std::abort();
    ++scans;
  }
  void on_reply(const slant::hokuyo::ScipReplyInfo& info,
                const slant::hokuyo::ScipReplyLines&) override {
    if (info.status.size() > 2) std::abort();
  }
  void on_error(const slant::hokuyo::ScipError&) override {}
  std::uint64_t scans = 0;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  CheckingListener listener;
  slant::hokuyo::ScipParser parser(listener);
  // The first byte picks the chunk size (1..256), the rest is the stream.
  const std::size_t chunk = size > 0 ? std::size_t{data[0]} + 1 : 1;
  const char* bytes = reinterpret_cast<const char*>(data) + (size > 0 ? 1 : 0);
  const std::size_t n = size > 0 ? size - 1 : 0;
  for (std::size_t at = 0; at < n; at += chunk) {
    parser.feed(bytes + at, n - at < chunk ? n - at : chunk);
  }
  const auto& c = parser.counters();
  if (c.bytes_total != n || parser.offset() != n) std::abort();
  if (c.scans_ok != listener.scans) std::abort();
  if (c.bytes_delivered + c.bytes_skipped > c.bytes_total) std::abort();
  return 0;
}
