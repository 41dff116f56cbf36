#pragma once
// A pre-filter of one scan's ranges, in step order, before any point is made:
// it removes the returns a real scanner makes up, by the geometry of the
// neighbouring rays, and keeps thin real objects.
//
//  - Mixed pixels (the "veil" at a depth edge): a beam that straddles a near and
//    a far surface returns a range between them. Such a return lies between its
//    two neighbours in range, and the lines to both of them run nearly along the
//    ray (the shadow filter's angle test: less than veil_max_angle_deg between
//    the ray and the line to the neighbour's point). Removed.
//  - Isolated spurious returns (dust, debris, rain, sun): a single return much
//    nearer than both neighbours (or with no return beside it). Removed unless a
//    recent scan had a return within a few steps and a few centimetres of it:
//    a 0.1 m pillar at 25 m or a wire covers one step or less, but returns
//    again and again where it is; dust does not. A thin wire fills too little
//    of the beam to return in every scan; between its sightings the aircraft
//    flies on, so beyond the dust's few metres a return that stood out of its
//    neighbours in the scans before also confirms, in a window that widens
//    with the scans between as far as the motion moves a fixed object.
//
// A removed value is replaced by the code RangeCode::kOther (5), so that what
// follows sees no return there (and does not count it as a "no object").
// All memory is inside the object; apply() allocates nothing and its loops are
// bounded by the scan's size and the configured window.
#include <array>
#include <cstdint>

#include "slant/scan.hpp"

namespace slant {

struct ScanFilterConfig {
  bool enabled = true;
  // Mixed pixels: the largest angle between a ray and the line from its return
  // to a neighbour's return that still counts as running along the ray.
  // Ground seen across the scan line, even at 60 deg from the front, makes
  // about 30 deg; the veil at a depth edge a degree or two.
  double veil_max_angle_deg = 15.0;
  // Spurious returns: a neighbour is "far" when it is this much farther than
  // the return (the larger of the two), or has no return at all.
  double spurious_min_jump_m = 0.3;
  double spurious_min_jump_rel = 0.10;  // of the return's range
  // Confirmation of an isolated return by the scans before: a return within
  // this many steps either side ...
  int confirm_window_steps = 8;
  // ... and within this range difference (+ confirm_range_rel * range) ...
  double confirm_range_m = 0.10;
  double confirm_range_rel = 0.05;
  // ... in one of this many scans before (1 .. ScanFilter::kMaxHistory).
  int history_scans = 4;
  // Beyond moving_min_range_m, also a return that stood out of its neighbours
  // (nearer than one of them by the jump, or isolated) in one of the last
  // moving_history_scans scans (up to kMaxHistory), the window wider for each
  // scan between: by confirm_drift_steps either side (a turn, the object's
  // sweep across the view) and by confirm_closing_rel of the range nearer now
  // (an object the aircraft flies toward: 0.04 is 0.4 m a scan at 10 m; a
  // wire, seen in one scan of four or five, moves 0.5-1 m and some steps
  // between sightings at 5 m/s).
  double moving_min_range_m = 3.0;
  int moving_history_scans = 8;
  int confirm_drift_steps = 4;
  double confirm_closing_rel = 0.04;
};

class ScanFilter {
 public:
  static constexpr int kMaxHistory = 8;
  // The value that replaces a removed return.
  static constexpr std::uint32_t kRemovedCode = static_cast<std::uint32_t>(RangeCode::kOther);

  enum class Removal : std::uint8_t { kKept, kVeil, kSpurious };

  struct Stats {
    int veils = 0;      // mixed pixels removed
    int spurious = 0;   // isolated returns removed
    int confirmed = 0;  // isolated returns kept because recent scans had them
  };

  explicit ScanFilter(const ScanFilterConfig& config = {});

  // Filters one scan. The result is a copy held by the filter, valid until the
  // next call; with the filter disabled it is the input itself. The raw ranges
  // (but for the mixed pixels) are remembered for the confirmation of the next
  // scans, so that a thin object's first sighting, removed, confirms the second.
  const Scan& apply(const Scan& in);

  // What apply() did to value i of the last scan (i in [0, count)).
  Removal removal(int i) const {
    return i >= 0 && i < kMaxSteps ? removal_[static_cast<std::size_t>(i)] : Removal::kKept;
  }
  const Stats& stats() const { return stats_; }
  const ScanFilterConfig& config() const { return config_; }

  // Forgets the scans before (a gap in the data, a new flight).
  void reset();

 private:
  bool confirmed(int step, std::uint32_t range_mm) const;

  ScanFilterConfig config_;
  double tan_veil_ = 0.0;
  Scan out_;
  std::array<std::uint32_t, kMaxSteps + 6> padded_{};
  std::array<Removal, kMaxSteps> removal_{};
  // Raw ranges of the last scans by step, mixed pixels as 0 (0: no value),
  // the newest at history_next_ - 1; and which of them stood out.
  std::array<std::array<std::uint32_t, kMaxSteps>, kMaxHistory> history_{};
  std::array<std::array<bool, kMaxSteps>, kMaxHistory> stood_out_{};
  std::array<bool, kMaxSteps> stands_out_{};  // this scan's
  int history_next_ = 0;
  int history_filled_ = 0;
  Stats stats_;
};

}  // namespace slant
