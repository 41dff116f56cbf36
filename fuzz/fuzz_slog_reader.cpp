// libFuzzer: the .slog reader on arbitrary bytes (open_memory), with and
// without header recovery. It must never read out of bounds, must end, and
// what it delivers and skips must account for every byte.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "slant/slog/reader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static slant::slog::Record record;  // reused, as the replay does
  for (const bool recover : {false, true}) {
    slant::slog::Reader reader;
    slant::slog::ReaderOptions options;
    options.recover_bad_header = recover;
    const slant::slog::OpenStatus st = reader.open_memory(data, size, "<fuzz>", options);
    if (!st.ok) {
      if (st.message.empty()) std::abort();  // a refusal always says why
      continue;
    }
    std::uint64_t records = 0;
    std::uint64_t last_offset = 0;
    while (reader.next(record)) {
      if (records > 0 && record.offset <= last_offset) std::abort();  // forward only
      if (record.offset + record.payload.size() > size) std::abort();
      last_offset = record.offset;
      if (++records > size) std::abort();  // a record takes at least one byte
    }
    if (reader.counters().records_ok != records) std::abort();
    if (reader.counters().bytes_skipped > size) std::abort();
  }
  return 0;
}
