#pragma once
// Step 3 of the method: obstacles as growing axis-aligned boxes (local NED).
// A point joins a box when it lies inside the box's shell (the box grown by
// growing_m); the box then grows to contain it. Otherwise it starts a box.
// After each scan, boxes closer than combining_m merge.
//
// Memory is bounded: a fixed pool of boxes, boxes far from the aircraft are
// retired, and "which box" is answered by a 2-D grid hash over the boxes'
// shells, so its cost does not depend on how long the flight has been.
//
// Cost per scan is bounded by what the scan touches, however often an object
// is flown over again: a cell of the grid lists exactly the live boxes whose
// shell covers it (a box leaves its cells when it is merged away or retired),
// so lookups and the merge test of a touched box meet only present
// neighbours; and a box's distance from the aircraft is looked at again only
// once the aircraft has flown far enough for it to possibly exceed the retire
// distance (a schedule keyed on the distance flown), not on every scan.
// Which of several boxes in reach a point joins, or a box merges first, follows
// the order in which boxes registered with the cells since the index was last
// rebuilt (kept beside the live lists and walked only when there is a choice),
// so results do not depend on how the live lists are kept.
#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace slant {

struct BoxConfig {
  double growing_m = 0.1;          // shell around a box that catches new points
  double combining_m = 0.1;        // boxes closer than this merge
  double retire_distance_m = 40.0; // boxes farther (horizontally) from the aircraft are retired
  int capacity = 4096;             // boxes alive at once; when full, the farthest is retired
  double cell_m = 1.0;             // grid cell of the lookup index
};

// Hits of a box on one 0.1 m column of the horizontal plane: a pillar is a
// column whose vertical extent grows scan after scan; a flag or a wire
// hanging on it spreads over many short columns. Lets a pillar's own core be
// told apart from what a merge added to its box.
struct BoxColumn {
  std::int32_t key_n = 0, key_e = 0;  // floor(n / kColumnM), floor(e / kColumnM)
  float min_d = 0, max_d = 0;
  float sum_n = 0, sum_e = 0;    // hit positions, relative to the column's corner
  float view_n = 0, view_e = 0;  // sum of the horizontal unit directions the hits were seen from
  float min_lift = 0, max_lift = 0;  // the least and the most a hit stood above its own scan's ground [m]
  std::uint16_t count = 0;
  std::uint16_t scans = 0;       // distinct scans that hit it
  std::int64_t last_scan = -1;
};

struct Box {
  static constexpr int kColumns = 8;
  static constexpr double kColumnM = 0.1;
  std::uint32_t id = 0;  // unique over the flight; a merge keeps the older id
  Eigen::Vector3d min_ned = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_ned = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_ned = Eigen::Vector3d::Zero();  // sum of hits, for the centroid
  int hits = 0;
  std::int64_t first_scan = 0;
  std::int64_t last_scan = 0;
  int scans_hit = 0;  // distinct scans with hits (merged boxes: the larger of the two)
  int n_columns = 0;
  std::array<BoxColumn, kColumns> columns{};
  // Changes whenever the box does (a point joins, a merge, a new box in the
  // slot), unique over the flight: what is derived from a box can be cached
  // per slot (BoxMerger::slot) and recomputed only when this moves.
  std::uint64_t revision = 0;
  Eigen::Vector3d centroid() const { return sum_ned / static_cast<double>(hits); }
  Eigen::Vector3d size() const { return max_ned - min_ned; }
};

// Gap between two boxes: the largest per-axis separation (0 when they overlap).
double box_gap(const Box& a, const Box& b);

// The pillar-like core of a box: its tallest column and the neighbouring
// columns nearly as tall. Centroid corrected by half the expected pillar
// width along the viewing direction (a scanner sees the near face only).
struct PillarCore {
  bool ok = false;
  Eigen::Vector2d center_ne = Eigen::Vector2d::Zero();
  double min_d = 0, max_d = 0;  // top (smaller d, NED) and bottom of the core's hits
  double footprint_m = 0;       // horizontal size of the core columns
  int hits = 0;
  int scans = 0;                // distinct scans that hit the tallest column
  double base_lift_m = 0;       // the least and the most a core hit stood above its own scan's ground
  double lift_m = 0;
  double extent_m() const { return max_d - min_d; }
};
PillarCore pillar_core(const Box& box, double pillar_width_m);

class BoxMerger {
 public:
  explicit BoxMerger(const BoxConfig& config = {});  // allocates everything, once

  void begin_scan(std::int64_t scan_index);
  // Adds an obstacle point; returns the id of the box it joined or started.
  // view_ne: horizontal unit direction from the sensor to the point (or zero);
  // lift_m: its height above its own scan's ground (0 when not known: such
  // hits never make a gate tracker's pillar).
  std::uint32_t add_point(const Eigen::Vector3d& p_ned, const Eigen::Vector2d& view_ne = Eigen::Vector2d::Zero(),
                          double lift_m = 0.0);
  // Merges the boxes touched this scan and retires boxes far from the aircraft.
  void end_scan(const Eigen::Vector3d& aircraft_ned);

  // Boxes alive now, in no particular order.
  int size() const { return static_cast<int>(alive_.size()); }
  const Box& operator[](int i) const { return pool_[static_cast<std::size_t>(alive_[static_cast<std::size_t>(i)])]; }
  // The pool slot of box i (0 .. capacity() - 1): stable while the box lives.
  int slot(int i) const { return alive_[static_cast<std::size_t>(i)]; }
  int capacity() const { return static_cast<int>(pool_.size()); }

  std::uint64_t boxes_created() const { return created_; }
  std::uint64_t boxes_merged() const { return merged_; }
  std::uint64_t boxes_retired() const { return retired_; }
  // Lookups in the grid index and the slots they probed, since construction:
  // the index's health (probes per lookup stay near 1 however long the flight).
  std::uint64_t index_lookups() const { return lookups_; }
  std::uint64_t index_probes() const { return probes_; }
  // Candidate boxes the merge test looked at, and distances from the aircraft
  // computed for retiring, since construction: per scan they stay bounded by
  // what the scans touch, not by how long the boxes have lived.
  std::uint64_t merge_candidates() const { return merge_candidates_; }
  std::uint64_t retire_checks() const { return retire_checks_; }
  const BoxConfig& config() const { return config_; }

 private:
  struct CellRange {
    std::int32_t x0 = 0, x1 = -1, y0 = 0, y1 = -1;
    bool contains(std::int32_t x, std::int32_t y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
    std::int64_t cells() const { return std::int64_t{x1 - x0 + 1} * (y1 - y0 + 1); }
  };
  struct Cell {
    std::int64_t key = 0;
    std::uint32_t stamp = 0;  // == generation_ when in use
    std::int32_t head = -1;   // first entry of the registrations (newest first, also of freed boxes)
    std::int32_t live = -1;   // first entry of the live boxes whose shell covers the cell
  };
  struct Entry {
    std::int32_t slot;
    std::int32_t next;
  };
  // When a box's distance from the aircraft is to be looked at again: once the
  // aircraft has flown `due_m` (horizontal path length since construction).
  struct Due {
    double due_m;
    std::uint64_t serial;  // of the box it was made for: stale once the slot is freed or reused
    std::int32_t slot;
    bool operator<(const Due& o) const { return due_m > o.due_m; }  // min-heap via std::*_heap
  };

  int new_box(const Eigen::Vector3d& p);
  void free_box(int slot);
  bool in_shell(const Box& b, const Eigen::Vector3d& p, double margin) const;
  CellRange shell_cells(const Box& b, double margin) const;
  void register_box(int slot);  // adds the cells of its shell not yet registered
  void unregister_box(int slot);  // takes it out of every cell (and the large list)
  void unlink(Cell& c, int slot);
  std::int32_t new_live_entry();
  int find_box_by_registration(const Eigen::Vector3d& p, const Cell* c);
  bool any_large_in_shell(const Eigen::Vector3d& p) const;
  int merge_partner(int slot);
  void schedule(int slot, double due_m);
  void rebuild_schedule();
  Cell* find_cell(std::int32_t x, std::int32_t y, bool create);
  void rebuild_index();
  int find_box(const Eigen::Vector3d& p);
  bool merge_neighbours(int slot);
  void retire_far(const Eigen::Vector3d& aircraft_ned);

  BoxConfig config_;
  std::vector<Box> pool_;
  std::vector<CellRange> registered_;  // per slot: the cells its shell covers
  std::vector<CellRange> indexed_;     // per slot: the cells that hold an entry of it
  std::vector<std::int32_t> alive_;     // slots in use
  std::vector<std::int32_t> alive_pos_; // slot -> index in alive_, -1 when free
  std::vector<std::int32_t> free_;      // free slots
  std::vector<std::int32_t> touched_;   // slots touched this scan
  std::vector<std::int32_t> large_;     // slots whose shell covers too many cells to index
  std::vector<std::uint64_t> serial_;   // per slot: which box lives there (new_box counts)
  std::vector<Due> due_;                // heap of retire checks
  std::vector<std::int32_t> retiring_;  // slots found far this scan
  std::vector<Due> rescheduled_;        // checks of this scan, pushed once the due ones are popped
  std::vector<Cell> cells_;
  std::vector<Entry> entries_;       // registrations, appended until the index is rebuilt
  std::vector<Entry> live_entries_;  // live lists; freed entries are reused
  std::vector<std::uint32_t> seen_;  // per slot: == seen_stamp_ when met in this merge round
  std::uint32_t seen_stamp_ = 0;
  std::size_t cells_used_ = 0;
  std::size_t entries_used_ = 0;
  std::int32_t free_live_ = -1;     // head of the free list of live entries
  std::size_t live_top_ = 0;        // live entries ever handed out since the last rebuild
  int cell_shift_ = 64;  // 64 - log2(cells_.size()): the hash takes the product's top bits
  std::uint32_t generation_ = 1;
  bool index_overflow_ = false;  // then lookups fall back to a scan over alive boxes
  std::int64_t scan_ = 0;
  std::uint32_t next_id_ = 1;
  std::uint64_t next_serial_ = 1;
  std::uint64_t next_revision_ = 1;
  double flown_m_ = 0.0;             // horizontal path of the aircraft, summed over end_scan
  Eigen::Vector2d last_aircraft_ = Eigen::Vector2d::Zero();
  bool have_aircraft_ = false;
  int last_slot_ = -1;  // consecutive points mostly hit the same box
  std::uint64_t created_ = 0, merged_ = 0, retired_ = 0;
  std::uint64_t lookups_ = 0, probes_ = 0;
  std::uint64_t merge_candidates_ = 0, retire_checks_ = 0;
};

}  // namespace slant
