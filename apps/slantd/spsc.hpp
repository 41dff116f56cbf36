#pragma once
// Single-producer single-consumer queues between the daemon's threads. The
// storage is allocated once, at construction; push and pop never allocate,
// never lock and never wait: a full queue refuses (the caller counts a drop).
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

namespace slant::daemon {

// Fixed-capacity ring of trivially copyable items.
template <typename T>
class SpscRing {
 public:
  explicit SpscRing(std::size_t capacity) : items_(capacity + 1) {}
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  // Producer: a slot to fill, or nullptr when full; then commit().
  T* begin_push() {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (next(tail) == head_.load(std::memory_order_acquire)) return nullptr;
    return &items_[tail];
  }
  void commit_push() {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    tail_.store(next(tail), std::memory_order_release);
  }
  bool push(const T& item) {
    T* slot = begin_push();
    if (!slot) return false;
    *slot = item;
    commit_push();
    return true;
  }

  // Consumer: the oldest item, or nullptr when empty; then pop().
  const T* front() const {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head == tail_.load(std::memory_order_acquire)) return nullptr;
    return &items_[head];
  }
  void pop() {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    head_.store(next(head), std::memory_order_release);
  }

  std::size_t capacity() const { return items_.size() - 1; }
  std::size_t size() const {
    const std::size_t h = head_.load(std::memory_order_acquire);
    const std::size_t t = tail_.load(std::memory_order_acquire);
    return t >= h ? t - h : t + items_.size() - h;
  }

 private:
  std::size_t next(std::size_t i) const { return i + 1 == items_.size() ? 0 : i + 1; }
  std::vector<T> items_;
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
};

// Variable-length records (channel, time, bytes) in one byte ring, for the
// recorder: a record is taken whole or not at all.
class RecordRing {
 public:
  struct Header {
    std::uint8_t channel;
    std::int64_t t_ns;
    std::uint32_t size;
  };
  // capacity_bytes: room for payloads and headers; max_records: records queued at once.
  RecordRing(std::size_t capacity_bytes, std::size_t max_records)
      : bytes_(capacity_bytes), max_records_(max_records) {}
  RecordRing(const RecordRing&) = delete;
  RecordRing& operator=(const RecordRing&) = delete;

  // Producer. False (nothing queued) when the record does not fit now.
  bool push(std::uint8_t channel, std::int64_t t_ns, const void* data, std::size_t size) {
    const std::size_t need = sizeof(Header) + size;
    const std::size_t head = head_.load(std::memory_order_acquire);
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (need > bytes_.size() - (tail - head) ||
        records_.load(std::memory_order_acquire) >= max_records_) {
      return false;
    }
    const Header h{channel, t_ns, static_cast<std::uint32_t>(size)};
    copy_in(tail, &h, sizeof h);
    copy_in(tail + sizeof h, data, size);
    records_.fetch_add(1, std::memory_order_acq_rel);
    tail_.store(tail + need, std::memory_order_release);
    return true;
  }

  // Consumer: the oldest record's header, false when empty.
  bool peek(Header& h) const {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head == tail_.load(std::memory_order_acquire)) return false;
    copy_out(head, &h, sizeof h);
    return true;
  }
  // Consumer: copies the oldest record's payload to out (h.size bytes) and removes it.
  void pop(const Header& h, std::uint8_t* out) {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    copy_out(head + sizeof h, out, h.size);
    records_.fetch_sub(1, std::memory_order_acq_rel);
    head_.store(head + sizeof h + h.size, std::memory_order_release);
  }

  std::size_t capacity_bytes() const { return bytes_.size(); }
  std::size_t records() const { return records_.load(std::memory_order_acquire); }

 private:
  // Positions grow without bound (64-bit: never wraps in practice); the byte
  // index is the position modulo the capacity.
  void copy_in(std::size_t pos, const void* src, std::size_t n) {
    if (n == 0) return;
    const std::size_t at = pos % bytes_.size();
    const std::size_t first = std::min(n, bytes_.size() - at);
    std::memcpy(bytes_.data() + at, src, first);
    std::memcpy(bytes_.data(), static_cast<const std::uint8_t*>(src) + first, n - first);
  }
  void copy_out(std::size_t pos, void* dst, std::size_t n) const {
    if (n == 0) return;
    const std::size_t at = pos % bytes_.size();
    const std::size_t first = std::min(n, bytes_.size() - at);
    std::memcpy(dst, bytes_.data() + at, first);
    std::memcpy(static_cast<std::uint8_t*>(dst) + first, bytes_.data(), n - first);
  }

  std::vector<std::uint8_t> bytes_;
  std::size_t max_records_;
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
  alignas(64) std::atomic<std::size_t> records_{0};
};

}  // namespace slant::daemon
