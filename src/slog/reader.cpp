#include "slant/slog/reader.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "endian.hpp"

namespace slant::slog {
namespace {

std::string hex32(std::uint32_t v) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%08x", v);
  return text;
}

}  // namespace

const char* to_string(DamageKind kind) {
  switch (kind) {
    case DamageKind::kBadSync: return "no REC1 sync where a record should start";
    case DamageKind::kBadLength: return "record length is impossible";
    case DamageKind::kBadCrc: return "record crc does not hold";
    case DamageKind::kTruncated: return "truncated last record";
    case DamageKind::kBadHeader: return "damaged file header";
  }
  return "damage";
}

std::string describe(const Damage& damage, std::string_view name) {
  std::string line(name);
  line += ": byte " + std::to_string(damage.offset) + ": " + to_string(damage.kind) + ", " +
          std::to_string(damage.skipped_bytes) + " bytes skipped";
  line += damage.kind == DamageKind::kTruncated ? " (dropped)" : " to the next intact record";
  return line;
}

Reader::~Reader() { close(); }

void Reader::close() {
  if (mapping_ != nullptr) ::munmap(mapping_, static_cast<std::size_t>(size_));
  mapping_ = nullptr;
  owned_.clear();
  owned_.shrink_to_fit();
  data_ = nullptr;
  size_ = 0;
  header_ok_ = false;
  version_ = 0;
  meta_ = {};
  first_record_ = pos_ = 0;
  damage_.clear();
  counters_ = {};
}

OpenStatus Reader::open(const std::string& path, const ReaderOptions& options) {
  close();
  name_ = path;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return {false, path + ": cannot open: " + std::strerror(errno)};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    return {false, path + ": cannot stat: " + std::strerror(err)};
  }
  if (S_ISREG(st.st_mode) && st.st_size > 0) {
    const auto length = static_cast<std::size_t>(st.st_size);
    void* map = ::mmap(nullptr, length, PROT_READ, MAP_PRIVATE, fd, 0);
    if (map != MAP_FAILED) {
      ::madvise(map, length, MADV_SEQUENTIAL);
      mapping_ = map;
      data_ = static_cast<const std::uint8_t*>(map);
      size_ = length;
    }
  }
  if (mapping_ == nullptr) {
    // Not mappable (a pipe, a special file): read it whole.
    std::uint8_t chunk[65536];
    for (;;) {
      const ssize_t n = ::read(fd, chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        const int err = errno;
        ::close(fd);
        close();
        return {false, path + ": read failed: " + std::strerror(err)};
      }
      if (n == 0) break;
      owned_.insert(owned_.end(), chunk, chunk + n);
    }
    data_ = owned_.data();
    size_ = owned_.size();
  }
  ::close(fd);  // a mapping stays valid after its descriptor is closed
  return read_header(options);
}

OpenStatus Reader::open_memory(const void* data, std::size_t size, std::string name,
                               const ReaderOptions& options) {
  close();
  name_ = std::move(name);
  data_ = static_cast<const std::uint8_t*>(data);
  size_ = size;
  return read_header(options);
}

OpenStatus Reader::read_header(const ReaderOptions& options) {
  std::string why;
  std::uint32_t meta_len = 0;
  if (size_ < kFileHeaderFixedBytes + kRecordCrcBytes) {
    why = size_ == 0 ? "empty file, no slog header"
                     : "file too short for a slog header (" + std::to_string(size_) + " bytes)";
  } else if (std::memcmp(data_, kFileMagic, sizeof kFileMagic) != 0) {
    why = "not a slog recording (byte 0: magic is not SLANTLOG)";
  } else if (detail::get_u16(data_ + 8) != kVersion) {
    why = "byte 8: unsupported version " + std::to_string(detail::get_u16(data_ + 8)) +
          " (this reader knows version 1)";
  } else if (detail::get_u16(data_ + 10) != 0) {
    why = "byte 10: unknown header flags " + std::to_string(detail::get_u16(data_ + 10));
  } else if ((meta_len = detail::get_u32(data_ + 12)) > kMaxMetaBytes ||
             kFileHeaderFixedBytes + meta_len + kRecordCrcBytes > size_) {
    why = "byte 12: meta_len " + std::to_string(meta_len) + " runs past the end of the file (" +
          std::to_string(size_) + " bytes)";
  } else {
    const std::size_t crc_at = kFileHeaderFixedBytes + meta_len;
    const std::uint32_t stored = detail::get_u32(data_ + crc_at);
    const std::uint32_t computed = crc32(data_, crc_at);
    if (stored != computed) {
      why = "byte " + std::to_string(crc_at) + ": header crc mismatch (stored " + hex32(stored) +
            ", computed " + hex32(computed) + ")";
    }
  }

  if (why.empty()) {
    header_ok_ = true;
    version_ = kVersion;
    meta_ = {reinterpret_cast<const char*>(data_ + kFileHeaderFixedBytes), meta_len};
    first_record_ = kFileHeaderFixedBytes + meta_len + kRecordCrcBytes;
    rewind();
    return {true, {}};
  }
  if (!options.recover_bad_header) {
    const std::string message = name_ + ": bad header: " + why;
    close();
    return {false, message};
  }
  header_ok_ = false;
  first_record_ = find_next_intact(0);
  rewind();
  return {true, name_ + ": bad header (recovering records by scanning): " + why};
}

void Reader::rewind() {
  pos_ = first_record_;
  damage_.clear();
  counters_ = {};
  if (data_ != nullptr && !header_ok_) note_damage(0, first_record_, DamageKind::kBadHeader);
}

Reader::Check Reader::check_record(std::uint64_t pos, std::uint32_t* payload_len) const {
  const std::uint64_t remaining = size_ - pos;
  const std::uint8_t* p = data_ + pos;
  const std::size_t sync_bytes = remaining < 4 ? static_cast<std::size_t>(remaining) : 4;
  if (std::memcmp(p, kRecordSync, sync_bytes) != 0) return Check::kBadSync;
  if (remaining < kRecordHeaderBytes) return Check::kTruncated;
  const std::uint32_t len = detail::get_u32(p + 16);
  if (len > kMaxPayloadBytes) return Check::kBadLength;
  if (remaining < kRecordOverheadBytes + len) return Check::kTruncated;
  const std::size_t crc_at = kRecordHeaderBytes + len;
  if (crc32(p + kRecordCrcStart, crc_at - kRecordCrcStart) != detail::get_u32(p + crc_at)) {
    return Check::kBadCrc;
  }
  *payload_len = len;
  return Check::kOk;
}

std::uint64_t Reader::find_next_intact(std::uint64_t from) const {
  const std::string_view all(reinterpret_cast<const char*>(data_), static_cast<std::size_t>(size_));
  const std::string_view sync(kRecordSync, sizeof kRecordSync);
  std::uint32_t len = 0;
  for (std::size_t at = all.find(sync, static_cast<std::size_t>(from));
       at != std::string_view::npos; at = all.find(sync, at + 1)) {
    if (check_record(at, &len) == Check::kOk) return at;
  }
  return size_;
}

void Reader::note_damage(std::uint64_t offset, std::uint64_t skipped, DamageKind kind) {
  ++counters_.damaged_regions;
  counters_.bytes_skipped += skipped;
  if (damage_.size() < kMaxDamageKept) damage_.push_back({offset, skipped, kind});
}

bool Reader::next(Record& record) {
  while (data_ != nullptr && pos_ < size_) {
    std::uint32_t len = 0;
    const Check check = check_record(pos_, &len);
    if (check == Check::kOk) {
      const std::uint8_t* p = data_ + pos_;
      record.channel = static_cast<Channel>(p[4]);
      record.t_ns = static_cast<std::int64_t>(detail::get_u64(p + 8));
      record.offset = pos_;
      record.payload.resize(len);
      if (len > 0) std::memcpy(record.payload.data(), p + kRecordHeaderBytes, len);
      pos_ += kRecordOverheadBytes + len;
      ++counters_.records_ok;
      return true;
    }
    const std::uint64_t resume = find_next_intact(pos_ + 1);
    DamageKind kind = DamageKind::kBadSync;
    switch (check) {
      case Check::kBadSync: kind = DamageKind::kBadSync; break;
      case Check::kBadLength: kind = DamageKind::kBadLength; break;
      case Check::kBadCrc: kind = DamageKind::kBadCrc; break;
      // Running past the end with intact records behind it: the length is bad.
      case Check::kTruncated:
        kind = resume < size_ ? DamageKind::kBadLength : DamageKind::kTruncated;
        break;
      case Check::kOk: break;
    }
    note_damage(pos_, resume - pos_, kind);
    pos_ = resume;
  }
  return false;
}

}  // namespace slant::slog
