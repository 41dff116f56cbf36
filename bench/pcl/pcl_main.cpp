// slant-bench-pcl: our per-scan pipeline against a PCL baseline doing the same
// job on the same points, side by side in one run.
//   slant-bench-pcl [--json FILE]
// The flight is scenarios/imav2010-clutter.toml (bench::clutter_scenario()).
// For every scan, in flight order:
//   ours: Pipeline::process() (steady_clock around the call);
//   PCL:  the NED points process() produced go into a window of the last scans
//         (the window the paper's g_rt regression uses: at least 20 scans and
//         all scans of the last 2 m of travel), pcl::SACSegmentation fits a
//         plane to the window (RANSAC), the current scan's points within the
//         distance threshold are ground and the rest obstacle, and
//         pcl::EuclideanClusterExtraction groups the window's obstacle points
//         into clusters (the baseline's obstacles). Timed from taking the
//         points to the clusters, kd-tree included, and in three stages.
//   The same baseline once more with a 0.3 m threshold (pcl_window_0.3m).
// Per-point truth comes from the simulator (SimScan::hit): which scenario
// object, or the ground, each return came from.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <pcl/ModelCoefficients.h>
#include <pcl/PointIndices.h>
#include <pcl/pcl_config.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include "flight.hpp"
#include "slant/pipeline.hpp"
#include "slant/sim/world.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using slant::PointClass;

double micros(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

// What a return truly is. A "bump" is a scenario object standing on the ground
// no taller than the 0.1 m lift (the grass bumps): neither method is expected
// to call it an obstacle, so it is counted apart from ground and obstacles.
enum class Truth : std::uint8_t { kGround, kBump, kObstacle, kNone };
constexpr int kTruths = 3;
const char* const kTruthNames[kTruths] = {"ground", "bump", "obstacle"};

std::vector<Truth> object_truths(const slant::sim::Scenario& s, double lift_m) {
  std::vector<Truth> t;
  for (const slant::sim::ObjectSpec& o : s.objects) {
    double height_m = 1e9;
    if (o.kind == slant::sim::ObjectKind::kBox) height_m = o.size[2];
    if (o.kind == slant::sim::ObjectKind::kCylinder) height_m = o.height_m;
    t.push_back(o.base_m == 0.0 && height_m <= lift_m ? Truth::kBump : Truth::kObstacle);
  }
  return t;
}

Truth truth_of(std::int32_t hit, const std::vector<Truth>& objects) {
  if (hit == slant::sim::World::kHitGround) return Truth::kGround;
  if (hit >= 0 && static_cast<std::size_t>(hit) < objects.size())
    return objects[static_cast<std::size_t>(hit)];
  return Truth::kNone;
}

// --- the PCL baseline ------------------------------------------------------------

struct BaselineParams {
  double distance_threshold_m = 0.1;  // the paper's 0.1 m lift
  int max_iterations = 1000;          // RANSAC cap (PCL stops earlier once 99 % sure)
  double probability = 0.99;          // PCL's default
  double cluster_tolerance_m = 0.15;
  int min_cluster_size = 1;  // every obstacle point belongs to a cluster, as every one joins a box
  // The window of the g_rt regression (slant::GroundConfig defaults).
  int min_scans = 20;
  double min_travel_m = 2.0;
  int min_points = 10;  // fewer: the pipeline gives no plane, the baseline classifies nothing
};

class PclBaseline {
 public:
  static constexpr int kHistory = slant::GroundSeparator::kHistory;

  explicit PclBaseline(const BaselineParams& p)
      : params_(p),
        ring_(static_cast<std::size_t>(kHistory) * slant::kMaxSteps),
        cloud_(new pcl::PointCloud<pcl::PointXYZ>),
        obstacles_(new pcl::PointIndices),
        tree_(new pcl::search::KdTree<pcl::PointXYZ>) {
    constexpr std::size_t kTypicalWindow = 64 * slant::kMaxSteps;
    cloud_->reserve(kTypicalWindow);
    obstacles_->indices.reserve(kTypicalWindow);
    inliers_.indices.reserve(kTypicalWindow);
    is_ground_.reserve(kTypicalWindow);
    window_.reserve(kHistory);
    seg_.setOptimizeCoefficients(true);
    seg_.setModelType(pcl::SACMODEL_PLANE);
    seg_.setMethodType(pcl::SAC_RANSAC);
    seg_.setDistanceThreshold(p.distance_threshold_m);
    seg_.setMaxIterations(p.max_iterations);
    seg_.setProbability(p.probability);
    clusterer_.setClusterTolerance(p.cluster_tolerance_m);
    clusterer_.setMinClusterSize(p.min_cluster_size);
    clusterer_.setMaxClusterSize(std::numeric_limits<int>::max());
    clusterer_.setSearchMethod(tree_);
  }

  // Takes the scan's points into the window and classifies them; false when it
  // cannot (no pose, too few points, no plane): the points stay unclassified.
  bool process(const slant::ScanResult& r) {
    const Clock::time_point t_start = Clock::now();
    n_current_ = 0;
    classified_ = false;
    clusters_.clear();
    stage_us_ = {0.0, 0.0, 0.0};
    if (r.pose_status != slant::PoseStatus::kOk) return false;
    if (have_last_) travel_m_ += (r.pose.p_ned - last_p_).norm();
    last_p_ = r.pose.p_ned;
    have_last_ = true;
    if (r.n_points < params_.min_points) return false;

    // Into the ring slot of this scan.
    Slot& slot = slots_[static_cast<std::size_t>(head_)];
    slot.count = r.n_points;
    slot.travel_m = travel_m_;
    pcl::PointXYZ* dst = &ring_[static_cast<std::size_t>(head_) * slant::kMaxSteps];
    for (int i = 0; i < r.n_points; ++i) {
      const Eigen::Vector3d& p = r.points[static_cast<std::size_t>(i)].p_ned;
      dst[i] = pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()),
                             static_cast<float>(p.z()));
    }
    last_slot_ = head_;
    head_ = (head_ + 1) % kHistory;
    if (n_slots_ < kHistory) ++n_slots_;

    // The window, newest first: the current scan's points are the cloud's first.
    window_.clear();
    std::size_t total = 0;
    for (int k = 0; k < n_slots_; ++k) {
      const int s = (last_slot_ - k + kHistory) % kHistory;
      const Slot& w = slots_[static_cast<std::size_t>(s)];
      if (k >= params_.min_scans && travel_m_ - w.travel_m > params_.min_travel_m) break;
      window_.push_back(s);
      total += static_cast<std::size_t>(w.count);
    }
    cloud_->resize(total);  // width = total, height = 1 (unorganised)
    std::size_t at = 0;
    for (const int s : window_) {
      const std::size_t n = static_cast<std::size_t>(slots_[static_cast<std::size_t>(s)].count);
      const pcl::PointXYZ* src = &ring_[static_cast<std::size_t>(s) * slant::kMaxSteps];
      std::copy(src, src + n, cloud_->points.begin() + static_cast<std::ptrdiff_t>(at));
      at += n;
    }

    const Clock::time_point t_cloud = Clock::now();
    seg_.setInputCloud(cloud_);
    seg_.segment(inliers_, plane_);
    const Clock::time_point t_plane = Clock::now();
    stage_us_[0] = micros(t_start, t_cloud);
    stage_us_[1] = micros(t_cloud, t_plane);
    if (inliers_.indices.empty() || plane_.values.size() != 4) return false;

    is_ground_.assign(total, 0);
    for (const int i : inliers_.indices) is_ground_[static_cast<std::size_t>(i)] = 1;
    n_current_ = r.n_points;
    classified_ = true;
    obstacles_->indices.clear();
    for (std::size_t i = 0; i < total; ++i) {
      if (!is_ground_[i]) obstacles_->indices.push_back(static_cast<int>(i));
    }
    if (!obstacles_->indices.empty()) {
      clusterer_.setInputCloud(cloud_);
      clusterer_.setIndices(obstacles_);
      clusterer_.extract(clusters_);
    }
    stage_us_[2] = micros(t_plane, Clock::now());
    return true;
  }

  // The last process() in stages [us]: window cloud built, plane, classes + clusters.
  const std::array<double, 3>& stage_us() const { return stage_us_; }

  bool classified() const { return classified_; }
  double threshold_m() const { return params_.distance_threshold_m; }
  // Class of point i of the current scan (its index in ScanResult::points).
  PointClass cls(int i) const {
    if (!classified_ || i >= n_current_) return PointClass::kUnclassified;
    return is_ground_[static_cast<std::size_t>(i)] ? PointClass::kGround : PointClass::kObstacle;
  }
  // Angle of the plane's normal from the vertical [deg].
  double tilt_deg() const {
    const std::vector<float>& c = plane_.values;
    const double norm = std::sqrt(double{c[0]} * c[0] + double{c[1]} * c[1] + double{c[2]} * c[2]);
    return std::acos(std::min(1.0, std::abs(double{c[2]}) / norm)) * 180.0 / 3.14159265358979323846;
  }
  // Signed distance of point i of the cloud to the plane, positive up.
  double height_above_plane(std::size_t i) const {
    const pcl::PointXYZ& p = (*cloud_)[i];
    const std::vector<float>& c = plane_.values;
    const double d = c[0] * p.x + c[1] * p.y + c[2] * p.z + c[3];
    return c[2] < 0 ? d : -d;  // NED: up is -z
  }
  const std::vector<pcl::PointIndices>& clusters() const { return clusters_; }
  // Ring slots of the window, newest (the current scan's) first, in cloud order;
  // points per slot; the slot the current scan went into.
  const std::vector<int>& window() const { return window_; }
  int slot_count(int slot) const { return slots_[static_cast<std::size_t>(slot)].count; }
  int current_slot() const { return last_slot_; }
  std::size_t cloud_size() const { return cloud_->size(); }

 private:
  struct Slot {
    int count = 0;
    double travel_m = 0.0;
  };
  BaselineParams params_;
  pcl::PointCloud<pcl::PointXYZ>::VectorType ring_;  // kHistory slots of kMaxSteps points
  std::array<Slot, kHistory> slots_{};
  int head_ = 0, n_slots_ = 0, last_slot_ = 0;
  double travel_m_ = 0.0;
  bool have_last_ = false;
  Eigen::Vector3d last_p_ = Eigen::Vector3d::Zero();
  std::vector<int> window_;

  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud_;
  pcl::SACSegmentation<pcl::PointXYZ> seg_;
  pcl::PointIndices inliers_;
  pcl::ModelCoefficients plane_;
  std::vector<std::uint8_t> is_ground_;  // per cloud point
  pcl::PointIndices::Ptr obstacles_;
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree_;
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> clusterer_;
  std::vector<pcl::PointIndices> clusters_;
  int n_current_ = 0;
  bool classified_ = false;
  std::array<double, 3> stage_us_{};
};


// --- classification tallies ------------------------------------------------------

constexpr int kClasses = 3;  // ground, obstacle, unclassified (PointClass order)
constexpr double kHighM = 0.2;

// One method's per-scan times and what it made of the points.
struct Method {
  std::string name;
  std::unique_ptr<PclBaseline> baseline;  // null for ours
  std::vector<double> times_us;
  std::array<std::array<std::int64_t, kClasses>, kTruths> points{};  // [truth][class]
  // True-obstacle points more than kHighM above the true ground: where a 0.1 m
  // height threshold can see them at all.
  std::array<std::int64_t, kClasses> high_obstacle{};
  std::vector<std::int64_t> object_as_obstacle;  // per scenario object
  std::vector<bool> object_in_obstacles;         // in a box (ours) / a cluster (PCL), at some scan
  // PCL only: the same planes with a signed rule (below the plane is ground,
  // only more than the threshold above is obstacle); not timed, for the record.
  std::int64_t below_plane_obstacles = 0, signed_ground_as_obstacle = 0, signed_obstacle_as_ground = 0;
  double window_points = 0, clusters = 0;
  std::int64_t planes = 0;
  std::array<std::vector<double>, 3> stage_us;  // PCL only, scans with a plane
  // Per scan with a plane: its tilt from the vertical (the field is level), and
  // the mean height of the scan's true-ground points above it.
  std::vector<double> tilt_deg, ground_offset_m;

  std::int64_t count(Truth t, PointClass c) const {
    return points[static_cast<std::size_t>(t)][static_cast<std::size_t>(c)];
  }
  std::int64_t classified(Truth t) const {
    return count(t, PointClass::kGround) + count(t, PointClass::kObstacle);
  }
  std::int64_t unclassified() const {
    std::int64_t n = 0;
    for (const auto& row : points) n += row[static_cast<std::size_t>(PointClass::kUnclassified)];
    return n;
  }
  std::int64_t high_classified() const { return high_obstacle[0] + high_obstacle[1]; }
};

double rate(std::int64_t n, std::int64_t of) {
  return of > 0 ? static_cast<double>(n) / static_cast<double>(of) : 0.0;
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const std::size_t colon = line.find(':');
      if (colon != std::string::npos) return line.substr(colon + 2);
    }
  }
  return "unknown";
}

std::string json_escape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) o += c;
  }
  return o;
}

const char* kind_name(slant::sim::ObjectKind k) {
  switch (k) {
    case slant::sim::ObjectKind::kBox: return "box";
    case slant::sim::ObjectKind::kCylinder: return "cylinder";
    case slant::sim::ObjectKind::kWire: return "wire";
  }
  return "?";
}

struct MeanSd {
  double mean = 0, sd = 0;
};
MeanSd mean_sd(const std::vector<double>& v) {
  MeanSd r;
  if (v.empty()) return r;
  for (const double x : v) r.mean += x;
  r.mean /= static_cast<double>(v.size());
  for (const double x : v) r.sd += (x - r.mean) * (x - r.mean);
  r.sd = std::sqrt(r.sd / static_cast<double>(v.size()));
  return r;
}

std::int64_t count_above(const std::vector<double>& v, double limit) {
  return std::count_if(v.begin(), v.end(), [limit](double x) { return x > limit; });
}

std::string count_and_rate(std::int64_t n, std::int64_t of) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%lld (%.3f %%)", static_cast<long long>(n), 100.0 * rate(n, of));
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  std::string json_path;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--json") == 0 && i + 1 < argc) {
      json_path = argv[++i];
    } else {
      std::fprintf(stderr, "usage: slant-bench-pcl [--json FILE]\n");
      return 2;
    }
  }

  const slant::sim::Scenario scenario = slant::bench::clutter_scenario();
  const slant::Config config = slant::bench::config_for(scenario);
  const slant::bench::DecodedFlight flight = slant::bench::decode_flight(scenario, true);
  const slant::sim::World world(scenario);
  const std::vector<Truth> objects = object_truths(scenario, config.pipeline.ground.lift_m);

  // The baseline over the g_rt window; and the same with a 0.3 m
  // threshold (about 2 sigma of how far a scan's ground lies off the window's
  // plane under the scenario's attitude noise), to show what a looser fit buys
  // and costs. One scan alone cannot be used: all its returns lie in the
  // scanner's own plane, which is what RANSAC then finds.
  BaselineParams window_params;
  window_params.distance_threshold_m = config.pipeline.ground.lift_m;
  window_params.min_scans = config.pipeline.ground.min_scans;
  window_params.min_travel_m = config.pipeline.ground.min_travel_m;
  window_params.min_points = config.pipeline.ground.min_points;
  BaselineParams loose_params = window_params;
  loose_params.distance_threshold_m = 0.3;

  auto pipeline = std::make_unique<slant::Pipeline>(config.pipeline);
  auto nav = std::make_unique<slant::NavBuffer>();
  std::vector<Method> methods(3);
  methods[0].name = "ours";
  methods[1].name = "pcl_window";
  methods[1].baseline = std::make_unique<PclBaseline>(window_params);
  methods[2].name = "pcl_window_0.3m";
  methods[2].baseline = std::make_unique<PclBaseline>(loose_params);
  const std::size_t n_scans = flight.scans.size();
  for (Method& m : methods) {
    m.times_us.reserve(n_scans);
    m.object_as_obstacle.assign(objects.size(), 0);
    m.object_in_obstacles.assign(objects.size(), false);
  }
  std::vector<std::int64_t> object_points(objects.size(), 0);
  // Truth of every ring point, beside the baselines' rings (outside their timing;
  // both write the same slot for the same scan).
  std::vector<std::int32_t> ring_truth(static_cast<std::size_t>(PclBaseline::kHistory) *
                                       slant::kMaxSteps);
  std::vector<std::size_t> offsets;
  offsets.reserve(PclBaseline::kHistory);
  std::int64_t points_total = 0, truth_missing = 0;
  double boxes_sum = 0;

  for (const slant::bench::DecodedFlight::Item& item : flight.order) {
    if (item.kind == slant::bench::FlightEvent::Kind::kNav) {
      nav->add(flight.navs[item.index].attitude);
      nav->add(flight.navs[item.index].position);
      continue;
    }
    const slant::Scan& scan = flight.scans[item.index];
    const Clock::time_point t0 = Clock::now();
    const slant::ScanResult& r = pipeline->process(scan, *nav);
    const Clock::time_point t1 = Clock::now();
    methods[0].times_us.push_back(micros(t0, t1));
    for (std::size_t m = 1; m < methods.size(); ++m) {
      const Clock::time_point a = Clock::now();
      const bool classified = methods[m].baseline->process(r);
      const Clock::time_point b = Clock::now();
      methods[m].times_us.push_back(micros(a, b));
      if (classified) {
        for (std::size_t k = 0; k < 3; ++k)
          methods[m].stage_us[k].push_back(methods[m].baseline->stage_us()[k]);
      }
    }
    boxes_sum += pipeline->boxes().size();

    const auto& hits = flight.hits[item.index];
    const bool slot_written =
        r.pose_status == slant::PoseStatus::kOk && r.n_points >= window_params.min_points;
    if (slot_written) {
      const int slot = methods[1].baseline->current_slot();
      if (slot != methods[2].baseline->current_slot()) {
        std::fprintf(stderr, "slant-bench-pcl: the baselines' rings went out of step\n");
        return 1;
      }
      std::int32_t* dst = &ring_truth[static_cast<std::size_t>(slot) * slant::kMaxSteps];
      for (int i = 0; i < r.n_points; ++i)
        dst[i] = hits[static_cast<std::size_t>(r.points[static_cast<std::size_t>(i)].step)];
    }

    // This scan's points, every method on the same points.
    for (int i = 0; i < r.n_points; ++i) {
      const slant::ClassifiedPoint& cp = r.points[static_cast<std::size_t>(i)];
      const std::int32_t hit = hits[static_cast<std::size_t>(cp.step)];
      const Truth t = truth_of(hit, objects);
      ++points_total;
      if (t == Truth::kNone) {
        ++truth_missing;
        continue;
      }
      if (hit >= 0) ++object_points[static_cast<std::size_t>(hit)];
      const bool high = t == Truth::kObstacle && world.height_above_ground_m(cp.p_ned) > kHighM;
      for (Method& m : methods) {
        const PointClass c = m.baseline ? m.baseline->cls(i) : cp.cls;
        ++m.points[static_cast<std::size_t>(t)][static_cast<std::size_t>(c)];
        if (high) ++m.high_obstacle[static_cast<std::size_t>(c)];
        if (hit >= 0 && c == PointClass::kObstacle) {
          ++m.object_as_obstacle[static_cast<std::size_t>(hit)];
          if (!m.baseline) m.object_in_obstacles[static_cast<std::size_t>(hit)] = true;  // every one joins a box
        }
        if (m.baseline && m.baseline->classified()) {
          const double h = m.baseline->height_above_plane(static_cast<std::size_t>(i));
          const bool signed_obstacle = h > m.baseline->threshold_m();
          if (c == PointClass::kObstacle && h < 0) ++m.below_plane_obstacles;
          if (t == Truth::kGround && signed_obstacle) ++m.signed_ground_as_obstacle;
          if (t == Truth::kObstacle && !signed_obstacle) ++m.signed_obstacle_as_ground;
        }
      }
    }

    // How the planes sit: tilt, and where this scan's true ground lies off them.
    for (Method& m : methods) {
      const bool has_plane = m.baseline ? m.baseline->classified() : r.plane.valid;
      if (!has_plane) continue;
      m.tilt_deg.push_back(m.baseline ? m.baseline->tilt_deg()
                                      : std::acos(std::min(1.0, -r.plane.up_ned.z())) * 180.0 /
                                            3.14159265358979323846);
      double sum = 0;
      int n = 0;
      for (int i = 0; i < r.n_points; ++i) {
        const slant::ClassifiedPoint& cp = r.points[static_cast<std::size_t>(i)];
        if (hits[static_cast<std::size_t>(cp.step)] != slant::sim::World::kHitGround) continue;
        sum += m.baseline ? m.baseline->height_above_plane(static_cast<std::size_t>(i))
                          : r.plane.height_above(cp.p_ned);
        ++n;
      }
      if (n > 0) m.ground_offset_m.push_back(sum / n);
    }

    // Which objects the PCL clusters hold (cloud index -> ring slot and point).
    for (std::size_t m = 1; m < methods.size(); ++m) {
      const PclBaseline& b = *methods[m].baseline;
      if (!b.classified()) continue;
      ++methods[m].planes;
      methods[m].window_points += static_cast<double>(b.cloud_size());
      methods[m].clusters += static_cast<double>(b.clusters().size());
      offsets.clear();
      std::size_t at = 0;
      for (const int s : b.window()) {
        offsets.push_back(at);
        at += static_cast<std::size_t>(b.slot_count(s));
      }
      for (const pcl::PointIndices& c : b.clusters()) {
        for (const int idx : c.indices) {
          const auto u = static_cast<std::size_t>(idx);
          const auto w = static_cast<std::size_t>(
              std::upper_bound(offsets.begin(), offsets.end(), u) - offsets.begin() - 1);
          const std::size_t slot = static_cast<std::size_t>(b.window()[w]);
          const std::int32_t hit = ring_truth[slot * slant::kMaxSteps + (u - offsets[w])];
          if (hit >= 0) methods[m].object_in_obstacles[static_cast<std::size_t>(hit)] = true;
        }
      }
    }
  }
  if (truth_missing > 0) {
    std::fprintf(stderr, "slant-bench-pcl: %lld points have no return in the simulator's truth\n",
                 static_cast<long long>(truth_missing));
    return 1;
  }

  std::vector<slant::bench::TimeStats> stats;
  for (const Method& m : methods) stats.push_back(slant::bench::time_stats(m.times_us));
  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  const std::string cpu = cpu_model();
  const unsigned cores = std::thread::hardware_concurrency();
  int obstacle_objects = 0, seen_objects = 0;
  std::vector<int> found(methods.size(), 0);
  for (std::size_t o = 0; o < objects.size(); ++o) {
    if (objects[o] != Truth::kObstacle) continue;
    ++obstacle_objects;
    if (object_points[o] > 0) ++seen_objects;
    for (std::size_t m = 0; m < methods.size(); ++m) found[m] += methods[m].object_in_obstacles[o] ? 1 : 0;
  }

  std::printf("slant-bench-pcl: %s, %zu scans, %lld points; %s, %u cores\n", scenario.name.c_str(),
              n_scans, static_cast<long long>(points_total), cpu.c_str(), cores);
  std::printf("PCL %s: SACSegmentation plane, RANSAC, threshold %.2f m, <= %d iterations, p %.2f, "
              "seed 12345 (PCL's fixed one), coefficients refined; EuclideanClusterExtraction "
              "tolerance %.2f m, min %d point(s), FLANN kd-tree; one core\n",
              PCL_VERSION_PRETTY, window_params.distance_threshold_m, window_params.max_iterations,
              window_params.probability, window_params.cluster_tolerance_m,
              window_params.min_cluster_size);
  std::printf("  window: the g_rt window, >= %d scans and all of the last %.1f m of travel\n",
              window_params.min_scans, window_params.min_travel_m);
  for (std::size_t m = 1; m < methods.size(); ++m) {
    std::printf("  %s: threshold %.2f m, mean %.0f window points, %.1f clusters\n",
                methods[m].name.c_str(), methods[m].baseline->threshold_m(),
                ratio(methods[m].window_points, static_cast<double>(methods[m].planes)),
                ratio(methods[m].clusters, static_cast<double>(methods[m].planes)));
  }
  std::printf("  ours: mean %.1f boxes alive\n\n", boxes_sum / static_cast<double>(std::max<std::size_t>(1, n_scans)));

  std::printf("%-26s %12s %12s %12s %12s %10s %10s\n", "per scan [us]", "median", "mean", "p99", "max",
              "x median", "x mean");
  for (std::size_t m = 0; m < methods.size(); ++m) {
    std::printf("%-26s %12.1f %12.1f %12.1f %12.1f %9.1fx %9.1fx\n", methods[m].name.c_str(),
                stats[m].median_us, stats[m].mean_us, stats[m].p99_us, stats[m].max_us,
                ratio(stats[m].median_us, stats[0].median_us), ratio(stats[m].mean_us, stats[0].mean_us));
  }
  std::printf("(x: time / ours)\n");
  // The baselines' stages: window cloud built; plane (SACSegmentation); classes,
  // obstacle indices and clusters (kd-tree built inside extract()).
  const char* const stage_names[3] = {"cloud", "plane", "clusters"};
  for (std::size_t m = 1; m < methods.size(); ++m) {
    for (std::size_t k = 0; k < 3; ++k) {
      const slant::bench::TimeStats st = slant::bench::time_stats(methods[m].stage_us[k]);
      std::printf("%-26s %12.1f %12.1f %12.1f %12.1f\n",
                  ("  " + methods[m].name + " " + stage_names[k]).c_str(), st.median_us, st.mean_us,
                  st.p99_us, st.max_us);
    }
  }
  std::printf("\n");

  std::printf("%-38s", "classification, all scans");
  for (const Method& m : methods) std::printf(" %22s", m.name.c_str());
  std::printf("\n");
  auto row = [&](const char* what, auto cell) {
    std::printf("%-38s", what);
    for (const Method& m : methods) std::printf(" %22s", cell(m).c_str());
    std::printf("\n");
  };
  auto num = [](std::int64_t n) { return std::to_string(n); };
  for (int t = 0; t < kTruths; ++t) {
    const Truth truth = static_cast<Truth>(t);
    row((std::string(kTruthNames[t]) + " points classified").c_str(),
        [&](const Method& m) { return num(m.classified(truth)); });
  }
  row("ground classified obstacle", [](const Method& m) {
    return count_and_rate(m.count(Truth::kGround, PointClass::kObstacle), m.classified(Truth::kGround));
  });
  row("bump classified obstacle", [](const Method& m) {
    return count_and_rate(m.count(Truth::kBump, PointClass::kObstacle), m.classified(Truth::kBump));
  });
  row("obstacle classified ground", [](const Method& m) {
    return count_and_rate(m.count(Truth::kObstacle, PointClass::kGround), m.classified(Truth::kObstacle));
  });
  char high_label[64];
  std::snprintf(high_label, sizeof high_label, "  of those > %.1f m above ground", kHighM);
  row(high_label, [](const Method& m) { return count_and_rate(m.high_obstacle[0], m.high_classified()); });
  row("points unclassified", [&](const Method& m) { return num(m.unclassified()); });
  char found_label[64];
  std::snprintf(found_label, sizeof found_label, "objects in a box/cluster (%d seen)", seen_objects);
  row(found_label, [&](const Method& m) {
    const std::size_t k = static_cast<std::size_t>(&m - methods.data());
    return std::to_string(found[k]) + " / " + std::to_string(obstacle_objects);
  });
  row("obstacle points below the plane", [](const Method& m) {
    return m.baseline ? std::to_string(m.below_plane_obstacles) : std::string("-");
  });
  row("signed rule: ground as obstacle", [](const Method& m) {
    return m.baseline ? count_and_rate(m.signed_ground_as_obstacle, m.classified(Truth::kGround))
                      : std::string("-");
  });
  row("signed rule: obstacle as ground", [](const Method& m) {
    return m.baseline ? count_and_rate(m.signed_obstacle_as_ground, m.classified(Truth::kObstacle))
                      : std::string("-");
  });
  std::printf("(signed rule, not timed: the same planes, below the plane = ground)\n");
  row("plane tilt [deg] median / max", [](const Method& m) {
    const slant::bench::TimeStats t = slant::bench::time_stats(m.tilt_deg);
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.2f / %.2f", t.median_us, t.max_us);
    return std::string(buf);
  });
  row("scans with the plane tilted > 5 deg", [](const Method& m) {
    return count_and_rate(count_above(m.tilt_deg, 5.0), static_cast<std::int64_t>(m.tilt_deg.size()));
  });
  row("scan's ground above the plane [m]", [](const Method& m) {
    const MeanSd g = mean_sd(m.ground_offset_m);
    char buf[48];
    std::snprintf(buf, sizeof buf, "%+.3f sd %.3f", g.mean, g.sd);
    return std::string(buf);
  });
  std::printf("(the field is level; last row: per scan, the mean height of its true-ground points)\n\n");

  std::printf("%-4s %-9s %-20s %8s", "obj", "kind", "where n,e [m]", "points");
  for (const Method& m : methods) std::printf(" %12s", m.name.c_str());
  std::printf("   (points classified obstacle)\n");
  for (std::size_t o = 0; o < objects.size(); ++o) {
    const slant::sim::ObjectSpec& spec = scenario.objects[o];
    char where[48];
    if (spec.kind == slant::sim::ObjectKind::kWire)
      std::snprintf(where, sizeof where, "%.1f,%.1f-%.1f,%.1f", spec.from[0], spec.from[1], spec.to[0],
                    spec.to[1]);
    else
      std::snprintf(where, sizeof where, "%.1f,%.1f", spec.center[0], spec.center[1]);
    std::printf("%-4zu %-9s %-20s %8lld", o, kind_name(spec.kind), where,
                static_cast<long long>(object_points[o]));
    for (const Method& m : methods) std::printf(" %12lld", static_cast<long long>(m.object_as_obstacle[o]));
    std::printf("%s\n", objects[o] == Truth::kBump ? "  bump" : "");
  }

  if (!json_path.empty()) {
    std::FILE* f = std::fopen(json_path.c_str(), "w");
    if (!f) {
      std::fprintf(stderr, "slant-bench-pcl: cannot write %s\n", json_path.c_str());
      return 1;
    }
    std::fprintf(f, "{\n  \"scenario\": \"%s\",\n  \"scans\": %zu,\n  \"points\": %lld,\n",
                 json_escape(scenario.name).c_str(), n_scans, static_cast<long long>(points_total));
    std::fprintf(f, "  \"cpu\": \"%s\",\n  \"cores\": %u,\n  \"pcl_version\": \"%s\",\n",
                 json_escape(cpu).c_str(), cores, PCL_VERSION_PRETTY);
    std::fprintf(f,
                 "  \"pcl_params\": {\"distance_threshold_m\": %.3f, \"max_iterations\": %d, "
                 "\"probability\": %.3f, \"seed\": 12345, \"cluster_tolerance_m\": %.3f, "
                 "\"min_cluster_size\": %d, \"window_min_scans\": %d, \"window_min_travel_m\": %.3f},\n",
                 window_params.distance_threshold_m, window_params.max_iterations,
                 window_params.probability, window_params.cluster_tolerance_m,
                 window_params.min_cluster_size, window_params.min_scans, window_params.min_travel_m);
    std::fprintf(f, "  \"ratio_median\": %.4f,\n  \"ratio_mean\": %.4f,\n",
                 ratio(stats[1].median_us, stats[0].median_us), ratio(stats[1].mean_us, stats[0].mean_us));
    std::fprintf(f, "  \"obstacle_objects\": %d,\n  \"seen_obstacle_objects\": %d,\n  \"methods\": {\n",
                 obstacle_objects, seen_objects);
    for (std::size_t k = 0; k < methods.size(); ++k) {
      const Method& m = methods[k];
      const slant::bench::TimeStats& t = stats[k];
      std::fprintf(f,
                   "    \"%s\": {\"median_us\": %.3f, \"mean_us\": %.3f, \"p99_us\": %.3f, \"max_us\": %.3f, "
                   "\"ratio_median\": %.4f, \"ratio_mean\": %.4f,\n",
                   m.name.c_str(), t.median_us, t.mean_us, t.p99_us, t.max_us,
                   ratio(t.median_us, stats[0].median_us), ratio(t.mean_us, stats[0].mean_us));
      std::fprintf(f,
                   "      \"ground_points\": %lld, \"ground_as_obstacle\": %lld, \"ground_as_obstacle_rate\": %.6f, "
                   "\"bump_points\": %lld, \"bump_as_obstacle\": %lld, \"bump_as_obstacle_rate\": %.6f,\n",
                   static_cast<long long>(m.classified(Truth::kGround)),
                   static_cast<long long>(m.count(Truth::kGround, PointClass::kObstacle)),
                   rate(m.count(Truth::kGround, PointClass::kObstacle), m.classified(Truth::kGround)),
                   static_cast<long long>(m.classified(Truth::kBump)),
                   static_cast<long long>(m.count(Truth::kBump, PointClass::kObstacle)),
                   rate(m.count(Truth::kBump, PointClass::kObstacle), m.classified(Truth::kBump)));
      std::fprintf(f,
                   "      \"obstacle_points\": %lld, \"obstacle_as_ground\": %lld, \"obstacle_as_ground_rate\": %.6f, "
                   "\"high_obstacle_points\": %lld, \"high_obstacle_as_ground\": %lld, "
                   "\"unclassified\": %lld, \"objects_found\": %d,\n"
                   "      \"tilt_median_deg\": %.3f, \"tilt_max_deg\": %.3f, \"scans_tilt_over_5deg\": %lld, "
                   "\"ground_offset_mean_m\": %.4f, \"ground_offset_sd_m\": %.4f",
                   static_cast<long long>(m.classified(Truth::kObstacle)),
                   static_cast<long long>(m.count(Truth::kObstacle, PointClass::kGround)),
                   rate(m.count(Truth::kObstacle, PointClass::kGround), m.classified(Truth::kObstacle)),
                   static_cast<long long>(m.high_classified()), static_cast<long long>(m.high_obstacle[0]),
                   static_cast<long long>(m.unclassified()), found[k],
                   slant::bench::time_stats(m.tilt_deg).median_us, slant::bench::time_stats(m.tilt_deg).max_us,
                   static_cast<long long>(count_above(m.tilt_deg, 5.0)), mean_sd(m.ground_offset_m).mean,
                   mean_sd(m.ground_offset_m).sd);
      if (m.baseline) {
        const char* const stage_keys[3] = {"cloud", "plane", "clusters"};
        for (std::size_t st = 0; st < 3; ++st) {
          const slant::bench::TimeStats ts = slant::bench::time_stats(m.stage_us[st]);
          std::fprintf(f, ",\n      \"%s_median_us\": %.3f, \"%s_mean_us\": %.3f", stage_keys[st],
                       ts.median_us, stage_keys[st], ts.mean_us);
        }
        std::fprintf(f,
                     ",\n      \"distance_threshold_m\": %.3f, \"mean_window_points\": %.1f, \"mean_clusters\": %.2f, "
                     "\"below_plane_obstacles\": %lld, \"signed_ground_as_obstacle\": %lld, "
                     "\"signed_obstacle_as_ground\": %lld",
                     m.baseline->threshold_m(), ratio(m.window_points, static_cast<double>(m.planes)),
                     ratio(m.clusters, static_cast<double>(m.planes)),
                     static_cast<long long>(m.below_plane_obstacles),
                     static_cast<long long>(m.signed_ground_as_obstacle),
                     static_cast<long long>(m.signed_obstacle_as_ground));
      }
      std::fprintf(f, "}%s\n", k + 1 < methods.size() ? "," : "");
    }
    std::fprintf(f, "  }\n}\n");
    if (std::fclose(f) != 0) {
      std::fprintf(stderr, "slant-bench-pcl: cannot write %s\n", json_path.c_str());
      return 1;
    }
  }
  return 0;
}
