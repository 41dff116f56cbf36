#include "slant/calibrate/recording_rays.hpp"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>

#include "slant/onboard_chain.hpp"  // nav_decoder_config: the navigation accepted as onboard
#include "slant/hokuyo/parser.hpp"
#include "slant/mavlink/nav_decoder.hpp"
#include "slant/nav_buffer.hpp"

namespace slant::calibrate {

namespace {

constexpr std::uint32_t kMinValidRangeMm = 20;  // below: SCIP error codes (DMIN is 23)
constexpr std::size_t kMaxPending = 64;         // scans waiting for navigation (1.6 s)

struct Candidate {
  int step;
  double range_m;
  std::int64_t t_ns;
  bool mirrored;
};

struct PendingScan {
  std::int64_t index = 0;
  std::int64_t t_last_ns = 0;
  int n = 0;
  std::array<Candidate, kMaxSteps> rays{};
};

class Collector : private hokuyo::ScipListener {
 public:
  Collector(const Config& config, const CollectOptions& options, const ProblemHandler& on_problem)
      : config_(config),
        sel_(options),
        on_problem_(on_problem),
        parser_(*this),
        decoder_(nav_decoder_config(config.links)),

        nav_(static_cast<std::int64_t>(std::llround(config.links.nav_timeout_s * 1e9))),
        pending_(kMaxPending) {}

  void scanner_bytes(const slog::Record& rec) {
    chunk_t_ns_ = rec.t_ns;
    parser_.feed(reinterpret_cast<const char*>(rec.payload.data()), rec.payload.size());
  }

  void nav_datagram(const slog::Record& rec) {
    decoder_.feed(rec.payload.data(), rec.payload.size(), rec.t_ns, batch_);
    for (int i = 0; i < batch_.attitude_count; ++i)
      if (nav_.add(batch_.attitude[static_cast<std::size_t>(i)])) ++out_.counters.nav_samples;
    for (int i = 0; i < batch_.position_count; ++i)
      if (nav_.add(batch_.position[static_cast<std::size_t>(i)])) ++out_.counters.nav_samples;
    flush(false);
  }

  RayCollection finish() {
    flush(true);
    RayCounters& c = out_.counters;
    c.scans_rejected = parser_.counters().scans_rejected;
    c.nav_datagrams = decoder_.counters().datagrams;
    c.nav_dropped = decoder_.counters().total_dropped();
    c.scan_stride = stride_;
    std::int64_t kept = 0, prev = -1;
    for (const GroundRay& r : out_.rays) {
      if (r.scan != prev) ++kept;
      prev = r.scan;
    }
    const std::uint64_t accounted = static_cast<std::uint64_t>(kept) + c.scans_without_returns +
                                    c.scans_without_nav + c.scans_turning;
    c.scans_thinned = c.scans > accounted ? c.scans - accounted : 0;
    return std::move(out_);
  }

 private:
  void on_scan(const Scan& s, const hokuyo::ScipReplyInfo&) override {
    const std::int64_t index = static_cast<std::int64_t>(out_.counters.scans++);
    if (s.count <= 0) return;
    // Placed in time as the onboard chain places it: the last byte came
    // transfer_delay after the last step was measured.
    const int last_step = s.step_of(s.count - 1);
    const std::int64_t t_step0 = chunk_t_ns_ - (last_step + 1) * s.step_period_ns -
                                 std::llround(config_.scanner.transfer_delay_ms * 1e6);
    if (n_pending_ == kMaxPending) flush_one();  // the navigation has stopped: go on without it
    PendingScan& p = pending_[(head_ + n_pending_) % kMaxPending];
    ++n_pending_;
    p.index = index;
    p.n = 0;
    p.t_last_ns = t_step0;
    const int stride = std::max(1, sel_.step_stride);
    for (int i = 0; i < s.count; ++i) {
      const int step = s.step_of(i);
      // The mirror's rays are not kappa's: all of them, for the mirror's own fit.
      const bool mirrored = config_.pipeline.mount.mirror.deflects(step);
      if (!mirrored && std::abs(scan_angle_rad(step)) > sel_.max_scan_angle_rad) continue;
      if (!mirrored && ((step - kFrontStep) % stride + stride) % stride >= s.cluster) continue;
      const std::uint32_t mm = s.range_mm[static_cast<std::size_t>(i)];
      if (mm < kMinValidRangeMm) continue;
      const double range_m = mm * 1e-3;
      if (range_m > config_.pipeline.max_range_m) continue;
      if (config_.pipeline.self_hit.masks(step, range_m)) continue;
      const std::int64_t t = t_step0 + step * s.step_period_ns;
      p.rays[static_cast<std::size_t>(p.n++)] = Candidate{step, range_m, t, mirrored};
      p.t_last_ns = std::max(p.t_last_ns, t);
    }
  }
  void on_reply(const hokuyo::ScipReplyInfo&, const hokuyo::ScipReplyLines&) override {}
  void on_error(const hokuyo::ScipError& e) override {
    if (!e.rejected || !on_problem_) return;
    const std::string_view cmd = hokuyo::command_name(e.command);
    const std::string_view why = hokuyo::reason_name(e.reason);
    char line[200];
    std::snprintf(line, sizeof line, "scanner stream byte %" PRIu64 ": %.*s reply rejected: %.*s",
                  e.offset, static_cast<int>(cmd.size()), cmd.data(), static_cast<int>(why.size()),
                  why.data());
    on_problem_(line);
  }

  // Places the scans the navigation has passed (all of them at the end).
  void flush(bool all) {
    while (n_pending_ > 0) {
      const PendingScan& p = pending_[head_];
      if (!all) {
        if (!nav_.has_attitude() || !nav_.has_position()) break;
        const std::int64_t reach = std::min(nav_.newest_attitude_ns(), nav_.newest_position_ns());
        if (reach < p.t_last_ns + sel_.nav_lead_ns) break;
      }
      flush_one();
    }
  }

  void flush_one() {
    const PendingScan& p = pending_[head_];
    head_ = (head_ + 1) % kMaxPending;
    --n_pending_;
    if (p.index % stride_ != 0) return;
    if (p.n == 0) {
      ++out_.counters.scans_without_returns;
      return;
    }
    Pose first, last;
    if (nav_.pose_at(p.rays[0].t_ns, first) != PoseStatus::kOk ||
        nav_.pose_at(p.rays[static_cast<std::size_t>(p.n - 1)].t_ns, last) != PoseStatus::kOk) {
      ++out_.counters.scans_without_nav;
      return;
    }
    if (first.q_ned_body.angularDistance(last.q_ned_body) > sel_.max_turn_in_scan_rad) {
      ++out_.counters.scans_turning;
      return;
    }
    const std::size_t start = out_.rays.size(), mirror_start = out_.mirror_rays.size();
    for (int i = 0; i < p.n; ++i) {
      const Candidate& c = p.rays[static_cast<std::size_t>(i)];
      Pose pose;
      if (nav_.pose_at(c.t_ns, pose, sel_.attitude_offset_ns) != PoseStatus::kOk) {
        out_.rays.resize(start);
        out_.mirror_rays.resize(mirror_start);
        ++out_.counters.scans_without_nav;
        return;
      }
      (c.mirrored ? out_.mirror_rays : out_.rays)
          .push_back(GroundRay{p.index, c.step, c.range_m, pose.q_ned_body, pose.p_ned});
    }
    if (out_.rays.size() > sel_.max_rays) thin();
  }

  // Keeps every other of the scans kept so far, and from now on.
  void thin() {
    stride_ *= 2;
    const int s = stride_;
    for (std::vector<GroundRay>* rays : {&out_.rays, &out_.mirror_rays})
      rays->erase(std::remove_if(rays->begin(), rays->end(), [s](const GroundRay& r) { return r.scan % s != 0; }),
                  rays->end());
  }

  const Config& config_;
  const CollectOptions& sel_;
  const ProblemHandler& on_problem_;
  hokuyo::ScipParser parser_;
  mavlink::NavDecoder decoder_;
  mavlink::NavBatch batch_;
  NavBuffer nav_;
  std::vector<PendingScan> pending_;
  std::size_t head_ = 0, n_pending_ = 0;
  std::int64_t chunk_t_ns_ = 0;
  int stride_ = 1;
  RayCollection out_;
};

}  // namespace

RayCollection collect_ground_rays(slog::Reader& reader, const Config& config,
                                  const CollectOptions& options, const ProblemHandler& on_problem) {
  auto collector = std::make_unique<Collector>(config, options, on_problem);
  reader.rewind();
  slog::Record rec;
  std::size_t damage_reported = 0;
  const auto report_damage = [&] {
    for (; damage_reported < reader.damage().size(); ++damage_reported)
      if (on_problem) on_problem(slog::describe(reader.damage()[damage_reported], reader.name()));
  };
  while (reader.next(rec)) {
    report_damage();
    if (rec.channel == slog::Channel::kScannerRx) collector->scanner_bytes(rec);
    else if (rec.channel == slog::Channel::kNavRx) collector->nav_datagram(rec);
  }
  report_damage();
  RayCollection out = collector->finish();
  out.counters.damaged_regions = reader.counters().damaged_regions;
  return out;
}

}  // namespace slant::calibrate
