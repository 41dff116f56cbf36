#include "slant/boxes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace slant {

namespace {
constexpr std::int64_t kMaxCellsPerBox = 64;  // bigger shells go to the short "large" list
constexpr std::size_t kMaxLarge = 256;
// A box is looked at again this much before the aircraft could have taken it
// past the retire distance (far more than the rounding of the distances).
constexpr double kDueMarginM = 1e-6;

std::size_t next_pow2(std::size_t v) {
  std::size_t p = 1;
  while (p < v) p <<= 1;
  return p;
}

std::int64_t cell_key(std::int32_t x, std::int32_t y) {
  return static_cast<std::int64_t>((static_cast<std::uint64_t>(static_cast<std::uint32_t>(x)) << 32) |
                                   static_cast<std::uint32_t>(y));
}

double horizontal_distance(const Box& b, const Eigen::Vector3d& p) {
  const double dn = std::max({b.min_ned.x() - p.x(), 0.0, p.x() - b.max_ned.x()});
  const double de = std::max({b.min_ned.y() - p.y(), 0.0, p.y() - b.max_ned.y()});
  return std::hypot(dn, de);
}
}  // namespace

namespace {
// Adds hits to the column of (n, e), making room by dropping the column with
// the fewest hits when all are in use.
void add_to_column(Box& b, const BoxColumn& add) {
  BoxColumn* col = nullptr;
  for (int i = 0; i < b.n_columns; ++i) {
    BoxColumn& c = b.columns[static_cast<std::size_t>(i)];
    if (c.key_n == add.key_n && c.key_e == add.key_e) col = &c;
  }
  if (col == nullptr) {
    if (b.n_columns < Box::kColumns) {
      col = &b.columns[static_cast<std::size_t>(b.n_columns++)];
    } else {
      col = &b.columns[0];
      for (BoxColumn& c : b.columns) {
        if (c.count < col->count) col = &c;
      }
      if (col->count > add.count) return;  // the new one is the weakest: drop it
    }
    *col = add;
    return;
  }
  col->min_d = std::min(col->min_d, add.min_d);
  col->max_d = std::max(col->max_d, add.max_d);
  col->sum_n += add.sum_n;
  col->sum_e += add.sum_e;
  col->view_n += add.view_n;
  col->view_e += add.view_e;
  col->min_lift = std::min(col->min_lift, add.min_lift);
  col->max_lift = std::max(col->max_lift, add.max_lift);
  col->count = static_cast<std::uint16_t>(std::min(65535, col->count + add.count));
  if (add.last_scan != col->last_scan) {
    col->scans = static_cast<std::uint16_t>(std::min(65535, col->scans + add.scans));
    col->last_scan = std::max(col->last_scan, add.last_scan);
  }
}

BoxColumn column_of(const Eigen::Vector3d& p, const Eigen::Vector2d& view, double lift, std::int64_t scan) {
  BoxColumn c;
  c.key_n = static_cast<std::int32_t>(std::floor(p.x() / Box::kColumnM));
  c.key_e = static_cast<std::int32_t>(std::floor(p.y() / Box::kColumnM));
  c.min_d = c.max_d = static_cast<float>(p.z());
  c.sum_n = static_cast<float>(p.x() - c.key_n * Box::kColumnM);
  c.sum_e = static_cast<float>(p.y() - c.key_e * Box::kColumnM);
  c.view_n = static_cast<float>(view.x());
  c.view_e = static_cast<float>(view.y());
  c.min_lift = c.max_lift = static_cast<float>(lift);
  c.count = 1;
  c.scans = 1;
  c.last_scan = scan;
  return c;
}
}  // namespace

PillarCore pillar_core(const Box& box, double pillar_width_m) {
  PillarCore core;
  const BoxColumn* tallest = nullptr;
  for (int i = 0; i < box.n_columns; ++i) {
    const BoxColumn& c = box.columns[static_cast<std::size_t>(i)];
    if (tallest == nullptr || c.max_d - c.min_d > tallest->max_d - tallest->min_d ||
        (c.max_d - c.min_d == tallest->max_d - tallest->min_d && c.count > tallest->count)) {
      tallest = &c;
    }
  }
  if (tallest == nullptr) return core;
  const double tall = tallest->max_d - tallest->min_d;
  double sn = 0, se = 0, vn = 0, ve = 0;
  std::int32_t kn0 = tallest->key_n, kn1 = kn0, ke0 = tallest->key_e, ke1 = ke0;
  core.min_d = tallest->max_d;
  core.max_d = tallest->min_d;
  core.base_lift_m = tallest->min_lift;
  for (int i = 0; i < box.n_columns; ++i) {
    const BoxColumn& c = box.columns[static_cast<std::size_t>(i)];
    if (std::abs(c.key_n - tallest->key_n) > 1 || std::abs(c.key_e - tallest->key_e) > 1) continue;
    if (c.max_d - c.min_d < 0.5 * tall) continue;
    sn += c.sum_n + c.count * c.key_n * Box::kColumnM;
    se += c.sum_e + c.count * c.key_e * Box::kColumnM;
    vn += c.view_n;
    ve += c.view_e;
    core.hits += c.count;
    core.min_d = std::min<double>(core.min_d, c.min_d);
    core.max_d = std::max<double>(core.max_d, c.max_d);
    core.base_lift_m = std::min<double>(core.base_lift_m, c.min_lift);
    core.lift_m = std::max<double>(core.lift_m, c.max_lift);
    kn0 = std::min(kn0, c.key_n);
    kn1 = std::max(kn1, c.key_n);
    ke0 = std::min(ke0, c.key_e);
    ke1 = std::max(ke1, c.key_e);
  }
  core.center_ne = Eigen::Vector2d(sn, se) / core.hits;
  // Each hit lies on a face: half a width behind it along its own view
  // (the mean of the hits' unit views, so views from the side count less).
  const Eigen::Vector2d view(vn, ve);
  core.center_ne += 0.5 * pillar_width_m * view / core.hits;
  core.footprint_m = std::max(kn1 - kn0 + 1, ke1 - ke0 + 1) * Box::kColumnM;
  core.scans = tallest->scans;
  core.ok = true;
  return core;
}

double box_gap(const Box& a, const Box& b) {
  double gap = 0.0;
  for (int k = 0; k < 3; ++k) {
    gap = std::max({gap, a.min_ned[k] - b.max_ned[k], b.min_ned[k] - a.max_ned[k]});
  }
  return gap;
}

BoxMerger::BoxMerger(const BoxConfig& config) : config_(config) {
  const auto cap = static_cast<std::size_t>(std::max(config_.capacity, 1));
  pool_.resize(cap);
  registered_.resize(cap);
  indexed_.resize(cap);
  serial_.assign(cap, 0);
  due_.reserve(4 * cap);
  retiring_.reserve(cap);
  rescheduled_.reserve(cap);
  alive_.reserve(cap);
  alive_pos_.assign(cap, -1);
  free_.reserve(cap);
  for (std::size_t i = cap; i-- > 0;) free_.push_back(static_cast<std::int32_t>(i));
  touched_.reserve(cap);
  large_.reserve(kMaxLarge);
  cells_.resize(next_pow2(cap * 8));
  while ((std::size_t{1} << (64 - cell_shift_)) < cells_.size()) --cell_shift_;
  entries_.resize(cap * 32);
  live_entries_.resize(cap * 32);
  seen_.assign(cap, 0);
}

bool BoxMerger::in_shell(const Box& b, const Eigen::Vector3d& p, double margin) const {
  return (p.array() >= b.min_ned.array() - margin).all() &&
         (p.array() <= b.max_ned.array() + margin).all();
}

BoxMerger::CellRange BoxMerger::shell_cells(const Box& b, double margin) const {
  const double inv = 1.0 / config_.cell_m;
  CellRange r;
  r.x0 = static_cast<std::int32_t>(std::floor((b.min_ned.x() - margin) * inv));
  r.x1 = static_cast<std::int32_t>(std::floor((b.max_ned.x() + margin) * inv));
  r.y0 = static_cast<std::int32_t>(std::floor((b.min_ned.y() - margin) * inv));
  r.y1 = static_cast<std::int32_t>(std::floor((b.max_ned.y() + margin) * inv));
  return r;
}

BoxMerger::Cell* BoxMerger::find_cell(std::int32_t x, std::int32_t y, bool create) {
  const std::int64_t key = cell_key(x, y);
  const std::size_t mask = cells_.size() - 1;
  // Fibonacci hashing: the top bits of the product depend on every bit of the
  // key (its low bits would depend on y alone, and a flight along x would pile
  // its cells into one probe chain that grows with the distance flown).
  std::size_t i = static_cast<std::size_t>(static_cast<std::uint64_t>(key) * 0x9E3779B97F4A7C15ull >>
                                           cell_shift_);
  ++lookups_;
  for (std::size_t probe = 0; probe < cells_.size(); ++probe, i = (i + 1) & mask) {
    ++probes_;
    Cell& c = cells_[i];
    if (c.stamp != generation_) {
      if (!create) return nullptr;
      if (cells_used_ + 1 > cells_.size() * 3 / 4) return nullptr;  // keep probes short
      c.key = key;
      c.stamp = generation_;
      c.head = -1;
      c.live = -1;
      ++cells_used_;
      return &c;
    }
    if (c.key == key) return &c;
  }
  return nullptr;
}

std::int32_t BoxMerger::new_live_entry() {
  if (free_live_ >= 0) {
    const std::int32_t e = free_live_;
    free_live_ = live_entries_[static_cast<std::size_t>(e)].next;
    return e;
  }
  if (live_top_ >= live_entries_.size()) return -1;
  return static_cast<std::int32_t>(live_top_++);
}

void BoxMerger::register_box(int slot) {
  const auto s = static_cast<std::size_t>(slot);
  const double margin = std::max(config_.growing_m, config_.combining_m);
  const CellRange old = registered_[s];
  const CellRange now = shell_cells(pool_[s], margin);
  registered_[s] = now;
  if (now.cells() > kMaxCellsPerBox) {
    // Its cells of before keep it (until it is freed).
    if (old.cells() <= kMaxCellsPerBox || std::find(large_.begin(), large_.end(), slot) == large_.end()) {
      if (large_.size() < kMaxLarge) large_.push_back(slot); else index_overflow_ = true;
    }
    return;
  }
  indexed_[s] = now;
  for (std::int32_t x = now.x0; x <= now.x1; ++x) {
    for (std::int32_t y = now.y0; y <= now.y1; ++y) {
      if (old.contains(x, y)) continue;
      Cell* c = find_cell(x, y, true);
      // The live lists never hold more than the registrations.
      const std::int32_t e = c == nullptr || entries_used_ >= entries_.size() ? -1 : new_live_entry();
      if (e < 0) {
        index_overflow_ = true;
        return;
      }
      entries_[entries_used_] = Entry{slot, c->head};
      c->head = static_cast<std::int32_t>(entries_used_++);
      live_entries_[static_cast<std::size_t>(e)] = Entry{slot, c->live};
      c->live = e;
    }
  }
}

void BoxMerger::unlink(Cell& c, int slot) {
  for (std::int32_t* link = &c.live; *link >= 0; link = &live_entries_[static_cast<std::size_t>(*link)].next) {
    const std::int32_t e = *link;
    if (live_entries_[static_cast<std::size_t>(e)].slot != slot) continue;
    *link = live_entries_[static_cast<std::size_t>(e)].next;
    live_entries_[static_cast<std::size_t>(e)].next = free_live_;
    free_live_ = e;
    return;
  }
}

void BoxMerger::unregister_box(int slot) {
  const auto s = static_cast<std::size_t>(slot);
  // After an overflow the index is rebuilt at the end of the scan anyway.
  if (!index_overflow_) {
    const CellRange r = indexed_[s];
    for (std::int32_t x = r.x0; x <= r.x1; ++x) {
      for (std::int32_t y = r.y0; y <= r.y1; ++y) {
        if (Cell* c = find_cell(x, y, false)) unlink(*c, slot);
      }
    }
  }
  // A large box stays on the large list (skipped while its slot is free, and
  // not listed twice should the slot's next box grow large): until the rebuild.
  indexed_[s] = CellRange{};
  registered_[s] = CellRange{};
}

void BoxMerger::rebuild_index() {
  if (++generation_ == 0) {  // stamps wrapped: clear them once
    for (Cell& c : cells_) c.stamp = 0;
    generation_ = 1;
  }
  cells_used_ = 0;
  entries_used_ = 0;
  live_top_ = 0;
  free_live_ = -1;
  large_.clear();
  index_overflow_ = false;
  for (std::int32_t slot : alive_) {
    registered_[static_cast<std::size_t>(slot)] = CellRange{};
    indexed_[static_cast<std::size_t>(slot)] = CellRange{};
    register_box(slot);
  }
}

int BoxMerger::new_box(const Eigen::Vector3d& p) {
  if (free_.empty()) {
    // Pool full: retire the box farthest from the newest point.
    int worst = -1;
    double worst_d = -1.0;
    for (std::int32_t slot : alive_) {
      const double d = horizontal_distance(pool_[static_cast<std::size_t>(slot)], p);
      if (d > worst_d) { worst_d = d; worst = slot; }
    }
    free_box(worst);
    ++retired_;
  }
  const std::int32_t slot = free_.back();
  free_.pop_back();
  Box& b = pool_[static_cast<std::size_t>(slot)];
  b.id = next_id_++;
  b.min_ned = b.max_ned = b.sum_ned = p;
  b.hits = 1;
  b.first_scan = b.last_scan = scan_;
  b.scans_hit = 1;
  b.n_columns = 0;
  b.revision = next_revision_++;
  alive_pos_[static_cast<std::size_t>(slot)] = static_cast<std::int32_t>(alive_.size());
  alive_.push_back(slot);
  registered_[static_cast<std::size_t>(slot)] = CellRange{};
  indexed_[static_cast<std::size_t>(slot)] = CellRange{};
  register_box(slot);
  serial_[static_cast<std::size_t>(slot)] = next_serial_++;
  schedule(slot, flown_m_);  // looked at by this scan's end_scan, as every new box
  touched_.push_back(slot);
  ++created_;
  return slot;
}

void BoxMerger::free_box(int slot) {
  const auto s = static_cast<std::size_t>(slot);
  unregister_box(slot);
  serial_[s] = 0;  // its retire check goes stale
  const std::int32_t pos = alive_pos_[s];
  const std::int32_t moved = alive_.back();
  alive_[static_cast<std::size_t>(pos)] = moved;
  alive_pos_[static_cast<std::size_t>(moved)] = pos;
  alive_.pop_back();
  alive_pos_[s] = -1;
  free_.push_back(slot);
  if (last_slot_ == slot) last_slot_ = -1;
}

bool BoxMerger::any_large_in_shell(const Eigen::Vector3d& p) const {
  for (std::int32_t slot : large_) {
    if (alive_pos_[static_cast<std::size_t>(slot)] >= 0 &&
        in_shell(pool_[static_cast<std::size_t>(slot)], p, config_.growing_m)) {
      return true;
    }
  }
  return false;
}

// The first box in reach in the order of the registrations of the cell, then
// the large list: what a point joins when more than one box could take it.
int BoxMerger::find_box_by_registration(const Eigen::Vector3d& p, const Cell* c) {
  const double g = config_.growing_m;
  for (std::int32_t e = c ? c->head : -1; e >= 0; e = entries_[static_cast<std::size_t>(e)].next) {
    const std::int32_t slot = entries_[static_cast<std::size_t>(e)].slot;
    if (alive_pos_[static_cast<std::size_t>(slot)] >= 0 && in_shell(pool_[static_cast<std::size_t>(slot)], p, g)) {
      return slot;
    }
  }
  for (std::int32_t slot : large_) {
    if (alive_pos_[static_cast<std::size_t>(slot)] >= 0 && in_shell(pool_[static_cast<std::size_t>(slot)], p, g)) {
      return slot;
    }
  }
  return -1;
}

int BoxMerger::find_box(const Eigen::Vector3d& p) {
  const double g = config_.growing_m;
  if (last_slot_ >= 0 && in_shell(pool_[static_cast<std::size_t>(last_slot_)], p, g)) return last_slot_;
  if (index_overflow_) {
    for (std::int32_t slot : alive_) {
      if (in_shell(pool_[static_cast<std::size_t>(slot)], p, g)) return slot;
    }
    return -1;
  }
  const double inv = 1.0 / config_.cell_m;
  const Cell* c = find_cell(static_cast<std::int32_t>(std::floor(p.x() * inv)),
                            static_cast<std::int32_t>(std::floor(p.y() * inv)), false);
  // The live list of the cell holds every small box whose shell can hold p, in
  // the order of their registrations; a large box in reach may also sit in the
  // registrations of the cell from a slot's earlier box: then the order of the
  // registrations decides.
  int found = -1;
  for (std::int32_t e = c ? c->live : -1; e >= 0 && found < 0; e = live_entries_[static_cast<std::size_t>(e)].next) {
    const std::int32_t slot = live_entries_[static_cast<std::size_t>(e)].slot;
    if (in_shell(pool_[static_cast<std::size_t>(slot)], p, g)) found = slot;
  }
  if (large_.empty()) return found;
  if (!any_large_in_shell(p)) return found;
  return find_box_by_registration(p, c);
}

void BoxMerger::begin_scan(std::int64_t scan_index) {
  scan_ = scan_index;
  touched_.clear();
  last_slot_ = -1;
}

std::uint32_t BoxMerger::add_point(const Eigen::Vector3d& p, const Eigen::Vector2d& view_ne, double lift_m) {
  int slot = find_box(p);
  if (slot < 0) {
    slot = new_box(p);
    add_to_column(pool_[static_cast<std::size_t>(slot)], column_of(p, view_ne, lift_m, scan_));
  } else {
    Box& b = pool_[static_cast<std::size_t>(slot)];
    const bool grows = (p.array() < b.min_ned.array()).any() || (p.array() > b.max_ned.array()).any();
    b.min_ned = b.min_ned.cwiseMin(p);
    b.max_ned = b.max_ned.cwiseMax(p);
    b.sum_ned += p;
    ++b.hits;
    b.revision = next_revision_++;
    if (b.last_scan != scan_) {
      b.last_scan = scan_;
      ++b.scans_hit;
      touched_.push_back(slot);
    }
    add_to_column(b, column_of(p, view_ne, lift_m, scan_));
    if (grows) register_box(slot);
  }
  last_slot_ = slot;
  return pool_[static_cast<std::size_t>(slot)].id;
}

// The box `slot` merges with next: none (-1) when no other box is within
// combining_m. The live lists give every candidate; when there is more than
// one, the first in the order of the registrations is taken (cells by x, then
// y; each cell newest registration first; then the large list).
int BoxMerger::merge_partner(int slot) {
  const double m = config_.combining_m;
  const Box& a = pool_[static_cast<std::size_t>(slot)];
  const auto near = [&](std::int32_t other) {
    if (other == slot || alive_pos_[static_cast<std::size_t>(other)] < 0) return false;
    ++merge_candidates_;
    return box_gap(a, pool_[static_cast<std::size_t>(other)]) < m;
  };
  const CellRange r = shell_cells(a, m);
  if (index_overflow_ || r.cells() > kMaxCellsPerBox) {
    for (std::int32_t other : alive_) {
      if (near(other)) return other;
    }
    return -1;
  }
  if (++seen_stamp_ == 0) {
    std::fill(seen_.begin(), seen_.end(), 0u);
    seen_stamp_ = 1;
  }
  int first = -1, count = 0;
  for (std::int32_t x = r.x0; x <= r.x1 && count < 2; ++x) {
    for (std::int32_t y = r.y0; y <= r.y1 && count < 2; ++y) {
      const Cell* c = find_cell(x, y, false);
      for (std::int32_t e = c ? c->live : -1; e >= 0 && count < 2; e = live_entries_[static_cast<std::size_t>(e)].next) {
        const std::int32_t other = live_entries_[static_cast<std::size_t>(e)].slot;
        if (seen_[static_cast<std::size_t>(other)] == seen_stamp_) continue;
        seen_[static_cast<std::size_t>(other)] = seen_stamp_;
        if (near(other)) { first = other; ++count; }
      }
    }
  }
  for (std::size_t i = 0; i < large_.size() && count < 2; ++i) {
    const std::int32_t other = large_[i];
    if (seen_[static_cast<std::size_t>(other)] == seen_stamp_) continue;
    seen_[static_cast<std::size_t>(other)] = seen_stamp_;
    if (near(other)) { first = other; ++count; }
  }
  if (count < 2) return first;
  for (std::int32_t x = r.x0; x <= r.x1; ++x) {
    for (std::int32_t y = r.y0; y <= r.y1; ++y) {
      const Cell* c = find_cell(x, y, false);
      for (std::int32_t e = c ? c->head : -1; e >= 0; e = entries_[static_cast<std::size_t>(e)].next) {
        const std::int32_t other = entries_[static_cast<std::size_t>(e)].slot;
        if (near(other)) return other;
      }
    }
  }
  for (std::int32_t other : large_) {
    if (near(other)) return other;
  }
  return -1;  // not reached: the candidates above are among these
}

bool BoxMerger::merge_neighbours(int slot) {
  bool any = false;
  for (int other = merge_partner(slot); other >= 0; other = merge_partner(slot)) {  // each round removes one box
    Box& a = pool_[static_cast<std::size_t>(slot)];
    const Box& b = pool_[static_cast<std::size_t>(other)];
    a.revision = next_revision_++;
    a.id = std::min(a.id, b.id);
    a.min_ned = a.min_ned.cwiseMin(b.min_ned);
    a.max_ned = a.max_ned.cwiseMax(b.max_ned);
    a.sum_ned += b.sum_ned;
    a.hits += b.hits;
    a.first_scan = std::min(a.first_scan, b.first_scan);
    a.last_scan = std::max(a.last_scan, b.last_scan);
    a.scans_hit = std::max(a.scans_hit, b.scans_hit);
    for (int k = 0; k < b.n_columns; ++k) add_to_column(a, b.columns[static_cast<std::size_t>(k)]);
    free_box(other);
    ++merged_;
    register_box(slot);
    any = true;
  }
  return any;
}

void BoxMerger::schedule(int slot, double due_m) {
  if (due_.size() == due_.capacity()) {
    rebuild_schedule();  // stale checks piled up: every box is looked at once more
    return;
  }
  due_.push_back(Due{due_m, serial_[static_cast<std::size_t>(slot)], slot});
  std::push_heap(due_.begin(), due_.end());
}

void BoxMerger::rebuild_schedule() {
  due_.clear();
  for (std::int32_t slot : alive_) {
    due_.push_back(Due{flown_m_, serial_[static_cast<std::size_t>(slot)], slot});
  }
  std::make_heap(due_.begin(), due_.end());
}

void BoxMerger::retire_far(const Eigen::Vector3d& aircraft_ned) {
  const double limit = config_.retire_distance_m;
  retiring_.clear();
  if (!aircraft_ned.head<2>().allFinite()) {
    // No distance flown to go by: every box is looked at (none is retired by a
    // NaN position; an infinite one retires them all).
    for (std::int32_t slot : alive_) {
      ++retire_checks_;
      if (horizontal_distance(pool_[static_cast<std::size_t>(slot)], aircraft_ned) > limit) retiring_.push_back(slot);
    }
  } else {
    const Eigen::Vector2d here = aircraft_ned.head<2>();
    if (have_aircraft_) flown_m_ += std::hypot(here.x() - last_aircraft_.x(), here.y() - last_aircraft_.y());
    last_aircraft_ = here;
    have_aircraft_ = true;
    // A box at distance d is at most d + (distance flown since) away later:
    // it is looked at again once the aircraft has flown limit - d.
    rescheduled_.clear();
    while (!due_.empty() && due_.front().due_m <= flown_m_) {
      std::pop_heap(due_.begin(), due_.end());
      const Due d = due_.back();
      due_.pop_back();
      if (serial_[static_cast<std::size_t>(d.slot)] != d.serial) continue;  // freed since
      ++retire_checks_;
      const double dist = horizontal_distance(pool_[static_cast<std::size_t>(d.slot)], aircraft_ned);
      if (dist > limit) {
        retiring_.push_back(d.slot);
      } else {
        const double ahead = dist <= limit ? limit - dist - kDueMarginM : 0.1;  // NaN: soon again
        rescheduled_.push_back(Due{flown_m_ + std::max(ahead, 0.0), d.serial, d.slot});
      }
    }
    for (const Due& d : rescheduled_) {
      if (due_.size() == due_.capacity()) {
        rebuild_schedule();
        break;
      }
      due_.push_back(d);
      std::push_heap(due_.begin(), due_.end());
    }
  }
  // Freed in the order a sweep over the alive list from its back frees them
  // (each free moves the last box into the freed place): the list's order, and
  // so everything that walks it, is what that sweep leaves.
  std::sort(retiring_.begin(), retiring_.end(), [this](std::int32_t a, std::int32_t b) {
    return alive_pos_[static_cast<std::size_t>(a)] > alive_pos_[static_cast<std::size_t>(b)];
  });
  for (std::int32_t slot : retiring_) {
    free_box(slot);
    ++retired_;
  }
}

void BoxMerger::end_scan(const Eigen::Vector3d& aircraft_ned) {
  for (std::size_t i = 0; i < touched_.size(); ++i) {
    const std::int32_t slot = touched_[i];
    if (alive_pos_[static_cast<std::size_t>(slot)] >= 0) merge_neighbours(slot);
  }
  touched_.clear();
  retire_far(aircraft_ned);
  if (index_overflow_ || cells_used_ > cells_.size() / 2 || entries_used_ > entries_.size() * 3 / 4) {
    rebuild_index();
  }
}

}  // namespace slant
