#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "slant/height_filter.hpp"
#include "slant/terrain.hpp"

using namespace slant;

namespace {
// Ground rising 5 deg to the north: d = -tan(5 deg) * n.
double sloped_d(double n) { return -std::tan(5.0 * 3.14159265358979 / 180.0) * n; }

void scan_ground(TerrainGrid& g, double n0, double n1, double e0, double e1) {
  for (double n = n0; n <= n1; n += 0.1) {
    for (double e = e0; e <= e1; e += 0.1) g.add_ground_point(Eigen::Vector3d(n, e, sloped_d(n)), static_cast<std::int64_t>(n * 8));
  }
}
}  // namespace

TEST_CASE("the ground below is read from the plane through the cells around it") {
  TerrainGrid g;
  scan_ground(g, -5.0, 5.0, -5.0, 5.0);
  const TerrainQuery q = g.ground_below(1.0, 0.5);
  REQUIRE(q.ok);
  CHECK(q.ground_d == Approx(sloped_d(1.0)).margin(0.002));
  CHECK(q.slope_n == Approx(-std::tan(5.0 * 3.14159265358979 / 180.0)).margin(1e-3));
  CHECK(q.slope_e == Approx(0.0).margin(1e-3));
  CHECK(q.misfit_m < 0.01);
}

TEST_CASE("one-sided data on a slope still gives the ground at the centre") {
  TerrainGrid g;
  scan_ground(g, 0.0, 5.0, -5.0, 5.0);  // only north of the query point
  const TerrainQuery q = g.ground_below(0.2, 0.0);
  REQUIRE(q.ok);
  CHECK(q.ground_d == Approx(sloped_d(0.2)).margin(0.01));
}

TEST_CASE("ground not seen yet gives no answer") {
  TerrainGrid g;
  scan_ground(g, 10.0, 12.0, -3.0, 3.0);
  CHECK_FALSE(g.ground_below(0.0, 0.0).ok);
}

TEST_CASE("the grid is a ring that moves with the aircraft: old places are forgotten") {
  TerrainConfig config;
  config.cells_per_side = 64;  // 32 m square
  TerrainGrid g(config);
  scan_ground(g, -1.0, 1.0, -1.0, 1.0);
  REQUIRE(g.ground_below(0.0, 0.0).ok);
  // 32 m north the same slots are reused for new ground 3 m lower.
  for (double n = 31.0; n <= 33.0; n += 0.1) {
    for (double e = -1.0; e <= 1.0; e += 0.1) g.add_ground_point(Eigen::Vector3d(n, e, 3.0), 1000);
  }
  CHECK_FALSE(g.ground_below(0.0, 0.0).ok);
  const TerrainQuery q = g.ground_below(32.0, 0.0);
  REQUIRE(q.ok);
  CHECK(q.ground_d == Approx(3.0).margin(1e-6));
}

TEST_CASE("the height filter averages white noise and claims an honest uncertainty") {
  HeightFilter f;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.12);
  double sum_sq = 0.0;
  int n = 0;
  FilteredHeight out;
  for (int k = 0; k < 2000; ++k) {
    out = f.update(k * 25'000'000LL, 0.0, 0.0, true, 3.0 + noise(rng), 0.12);
    if (k > 100) {
      sum_sq += (out.height_m - 3.0) * (out.height_m - 3.0);
      ++n;
    }
  }
  const double rmse = std::sqrt(sum_sq / n);
  CHECK(rmse < 0.04);
  CHECK(out.valid);
  CHECK(out.sigma_m == Approx(rmse).epsilon(0.5));  // within a factor 1.5 either way
}

TEST_CASE("a climb is followed without lag from the vertical velocity") {
  HeightFilter f;
  double worst = 0.0;
  for (int k = 0; k < 400; ++k) {
    const double t = k * 0.025;
    const double h = 3.0 + 1.0 * t;  // climbing 1 m/s: vz = -1 (NED)
    const FilteredHeight& out = f.update(k * 25'000'000LL, -1.0, 0.0, true, h, 0.12);
    if (k > 10) worst = std::max(worst, std::abs(out.height_m - h));
  }
  CHECK(worst < 0.01);
}

TEST_CASE("a glitch is ignored, a real step is followed after a few scans") {
  HeightFilter f;
  std::int64_t t = 0;
  for (int k = 0; k < 100; ++k, t += 25'000'000) f.update(t, 0.0, 0.0, true, 3.0, 0.05);
  const FilteredHeight g = f.update(t, 0.0, 0.0, true, 1.0, 0.05);  // one ray on a box top
  t += 25'000'000;
  CHECK(g.glitch);
  CHECK(g.height_m == Approx(3.0).margin(0.01));
  HeightFilterConfig config;
  // The glitch above counts: the reset comes with the (count - 1)-th step measurement.
  FilteredHeight s;
  for (int k = 0; k < config.glitch_reset_count - 2; ++k, t += 25'000'000) {
    s = f.update(t, 0.0, 0.0, true, 2.0, 0.05);
    CHECK_FALSE(s.reset);
    CHECK(s.height_m == Approx(3.0).margin(0.01));
  }
  s = f.update(t, 0.0, 0.0, true, 2.0, 0.05);
  CHECK(s.reset);
  CHECK(s.height_m == Approx(2.0).margin(1e-9));
}

TEST_CASE("with gating off the filter averages what a too small prior noise would gate out") {
  // Heavy attitude noise: scans +-1.5 m about the truth, the white error still
  // the 0.15 m prior. Gated, the first scan's error shuts out the next ones
  // until the glitch count resets the filter; ungated, they are averaged.
  const double scans[] = {4.5, 1.5, 3.0, 3.0, 1.5, 4.5, 3.0, 3.0};
  HeightFilter gated, ungated;
  ungated.gate_measurements(false);
  FilteredHeight g, u;
  std::int64_t t = 0;
  for (const double z : scans) {
    g = gated.update(t, 0.0, 0.0, true, z, 0.15);
    u = ungated.update(t, 0.0, 0.0, true, z, 0.15);
    t += 25'000'000;
  }
  CHECK(g.height_m == Approx(4.5).margin(0.01));  // every later scan gated out
  CHECK(u.height_m == Approx(3.0).margin(0.05));  // the mean of all eight
  CHECK_FALSE(u.glitch);
}

TEST_CASE("after a gap without measurements the filter starts again") {
  HeightFilter f;
  f.update(0, 0.0, 0.0, true, 3.0, 0.05);
  f.update(25'000'000, 0.0, 0.0, true, 3.0, 0.05);
  const FilteredHeight& held = f.update(100'000'000, 0.0, 0.0, false, 0.0, 0.0);
  CHECK(held.valid);  // a short gap: the prediction
  const FilteredHeight& gone = f.update(2'100'000'000, 0.0, 0.0, false, 0.0, 0.0);  // beyond max_gap_s 2 s
  CHECK_FALSE(gone.valid);
  const FilteredHeight& again = f.update(2'125'000'000, 0.0, 0.0, true, 5.0, 0.05);
  CHECK(again.reset);
  CHECK(again.height_m == Approx(5.0));
}

TEST_CASE("a first measurement too uncertain is not given as a height") {
  HeightFilter f;
  CHECK(f.update(0, 0.0, 0.0, true, 3.0, 0.3).valid);  // sigma 0.3 m: still a height
  HeightFilter g;
  CHECK_FALSE(g.update(0, 0.0, 0.0, true, 3.0, 2.5).valid);  // sigma 2.5 m > max 2 m
}

TEST_CASE("a common error is not averaged away, and fades as measurements without it take over") {
  HeightFilter f;
  std::int64_t t = 0;
  FilteredHeight h;
  for (int i = 0; i < 400; ++i, t += 25'000'000) h = f.update(t, 0.0, 0.0, true, 3.0, 0.1, 0.3);
  CHECK(h.sigma_m >= 0.3);  // 400 scans with the same 0.3 m slope error: still 0.3 m
  CHECK(h.sigma_m < 0.32);
  for (int i = 0; i < 400; ++i, t += 25'000'000) h = f.update(t, 0.0, 0.0, true, 3.0, 0.1, 0.0);
  CHECK(h.sigma_m < 0.06);  // ten seconds of measurements without it
}

TEST_CASE("a gated-out measurement puts the estimate in doubt by half its disagreement") {
  HeightFilter f;
  std::int64_t t = 0;
  for (int i = 0; i < 40; ++i, t += 25'000'000) f.update(t, 0.0, 0.0, true, 3.0, 0.02);
  const FilteredHeight& h = f.update(t, 0.0, 0.0, true, 4.0, 0.02);
  CHECK(h.glitch);
  CHECK(h.height_m == Approx(3.0).margin(0.01));
  CHECK(h.sigma_m == Approx(0.5).margin(0.01));
}

TEST_CASE("noise estimate: the white error of a stream, robust to a step") {
  NoiseEstimate n(0.15);
  CHECK(n.variance() == Approx(0.0225));
  for (int i = 0; i < NoiseEstimate::kLag + NoiseEstimate::kLearnt - 1; ++i) n.add(0.0);
  CHECK_FALSE(n.learnt());  // kLearnt - 1 differences: still mostly the prior
  n.add(0.0);
  CHECK(n.learnt());
  n.reset();
  // Alternating +-0.1 m every four samples apart is a difference of 0.2 m: variance 0.02.
  for (int i = 0; i < 400; ++i) n.add(((i / 4) % 2 == 0) ? 0.1 : -0.1);
  CHECK(std::sqrt(n.variance()) == Approx(std::sqrt(0.02)).epsilon(0.02));
  for (int i = 0; i < 4; ++i) n.add(10.0);  // a 10 m step counts as 4 sigma once
  CHECK(std::sqrt(n.variance()) < 0.25);
}

TEST_CASE("terrain query: the plane's leverage grows where the cells lie to one side") {
  TerrainGrid g;
  for (double n = -1.5; n <= 1.5; n += 0.1)
    for (double e = -1.5; e <= 1.5; e += 0.1) g.add_ground_point(Eigen::Vector3d(n, e, 3.0), 1);
  const TerrainQuery centred = g.ground_below(0.0, 0.0, 0.05);
  REQUIRE(centred.ok);
  CHECK(centred.leverage == Approx(1.0).margin(0.05));
  const TerrainQuery edge = g.ground_below(1.4, 0.0, 0.05);  // the data ends 0.1 m beyond: mostly behind
  REQUIRE(edge.ok);
  CHECK(edge.leverage > 2.0);
  CHECK(edge.ground_d == Approx(3.0).margin(1e-6));
}

namespace {
// A scan line 14 m ahead (kappa 12 deg, 3 m up) whose pitch error delta moves
// it along its rays: deeper by R cos(kappa) delta and nearer by R sin(kappa) delta.
void add_line(LineProfile& lines, double aircraft_n, double ground_d_ahead, double delta_rad) {
  const double kappa = 12.0 * M_PI / 180.0, lead = 3.0 / std::tan(kappa), range = std::hypot(lead, 3.0);
  const Eigen::Vector2d placed(aircraft_n + lead, 0.0);
  const Eigen::Vector2d seen(aircraft_n + lead - range * std::sin(kappa) * delta_rad, 0.0);
  lines.add(seen, placed, ground_d_ahead + range * std::cos(kappa) * delta_rad);
}
}  // namespace

TEST_CASE("line profile: a hover's attitude noise is no slope, the prior holds") {
  LineProfile lines;
  std::mt19937 rng(5);
  std::normal_distribution<double> pitch(0.0, 0.5 * M_PI / 180.0);
  for (int k = 0; k < 2400; ++k) add_line(lines, 0.0, 3.0, pitch(rng));  // a minute in one place
  const double prior = std::tan(3.0 * M_PI / 180.0);
  const TerrainRise rise = lines.rise_between({0.0, 0.0}, {14.1, 0.0}, 0.12, SlopePrior{0.0, 0.0, prior}, 20.0);
  REQUIRE(rise.ok);
  // A plain fit of depth over the lines' seen places would find the rays'
  // own slope (1 / tan 12 deg) and carry the ground 14 m by metres.
  CHECK(std::abs(rise.delta_d) < 0.1);
  CHECK(rise.sigma_m == Approx(14.1 * prior).epsilon(0.05));
}

TEST_CASE("line profile: a pass over a 5 deg slope learns the slope, honest about it") {
  const double slope = std::tan(5.0 * M_PI / 180.0);  // the ground goes down northward
  std::mt19937 rng(6);
  std::normal_distribution<double> pitch(0.0, 0.5 * M_PI / 180.0);
  int within = 0;
  constexpr int kFlights = 40;
  for (int flight = 0; flight < kFlights; ++flight) {
    LineProfile lines;
    double n = 0.0;
    for (int k = 0; k < 80; ++k, n += 0.125) add_line(lines, n, 3.0 + slope * (n + 14.1), pitch(rng));  // 2 s at 5 m/s
    const SlopePrior prior{0.0, 0.0, std::tan(3.0 * M_PI / 180.0)};
    const TerrainRise rise = lines.rise_between({n, 0.0}, {n + 14.1, 0.0}, 0.12, prior, 20.0);
    REQUIRE(rise.ok);
    CHECK(rise.sigma_m < 0.2);  // far less than the prior's 0.74 m
    if (std::abs(rise.delta_d - (-slope * 14.1)) <= 2.0 * rise.sigma_m) ++within;
  }
  CHECK(within >= 34);  // about 95 % of 40 within 2 sigma
}

TEST_CASE("line profile: the two-part prior holds level ground near level and lets a slope through") {
  const double deg = M_PI / 180.0;
  const SlopePrior one_part{0.0, 0.0, std::tan(5.0 * deg)};
  const SlopePrior two_parts{0.5, std::tan(1.0 * deg), std::tan(5.0 * deg)};
  std::mt19937 rng(8);
  std::normal_distribution<double> pitch(0.0, 0.5 * deg);
  constexpr int kFlights = 40;
  // A second over level ground: the lines' noise alone fits a slope.
  double one_part_error = 0.0, two_parts_error = 0.0;
  for (int flight = 0; flight < kFlights; ++flight) {
    LineProfile lines;
    double n = 0.0;
    for (int k = 0; k < 40; ++k, n += 0.125) add_line(lines, n, 3.0, pitch(rng));
    one_part_error += std::abs(lines.rise_between({n, 0.0}, {n + 14.1, 0.0}, 0.12, one_part, 20.0).delta_d);
    two_parts_error += std::abs(lines.rise_between({n, 0.0}, {n + 14.1, 0.0}, 0.12, two_parts, 20.0).delta_d);
  }
  CHECK(two_parts_error < 0.8 * one_part_error);  // 0.75 on these draws
  // Two seconds over a 5 deg slope: the sloped part takes over, honest about it.
  const double slope = std::tan(5.0 * deg);
  int within = 0;
  double mean = 0.0;
  for (int flight = 0; flight < kFlights; ++flight) {
    LineProfile lines;
    double n = 0.0;
    for (int k = 0; k < 80; ++k, n += 0.125) add_line(lines, n, 3.0 + slope * (n + 14.1), pitch(rng));
    const TerrainRise rise = lines.rise_between({n, 0.0}, {n + 14.1, 0.0}, 0.12, two_parts, 20.0);
    REQUIRE(rise.ok);
    mean += rise.delta_d / kFlights;
    if (std::abs(rise.delta_d - (-slope * 14.1)) <= 2.0 * rise.sigma_m) ++within;
  }
  CHECK(mean == Approx(-slope * 14.1).margin(0.15));
  CHECK(within >= 34);
}

TEST_CASE("height filter: a measurement with an independent common error is weighed by its whole error") {
  HeightFilter shared, independent;
  std::int64_t t = 0;
  for (int i = 0; i < 400; ++i, t += 25'000'000) {
    shared.update(t, 0.0, 0.0, true, 3.0, 0.1, 0.3);
    independent.update(t, 0.0, 0.0, true, 3.0, 0.1, 0.3);
  }
  // The same slope error as before (correlation 1): only the white parts weigh.
  const FilteredHeight& a = shared.update(t, 0.0, 0.0, true, 3.2, 0.01, 0.3, 1.0);
  CHECK(a.height_m > 3.18);
  // A new source with an independent error as large: half way, and more certain.
  const FilteredHeight& b = independent.update(t, 0.0, 0.0, true, 3.2, 0.01, 0.3, 0.0);
  CHECK(b.height_m == Approx(3.1).margin(0.01));
  CHECK(b.sigma_m == Approx(0.3 / std::sqrt(2.0)).margin(0.01));
}

TEST_CASE("line profile: a step down leaves a shadow, below it the ground beyond the rim") {
  // A platform 0.5 m high ends at n = 14 m; its rim hides 2.35 m of the lower
  // ground from rays 12 deg down. Lines 0.125 m apart, as at 5 m/s.
  LineProfile lines;
  const double lead = 3.0 / std::tan(12.0 * M_PI / 180.0);
  double n = -10.0;  // the first line on the platform, 10 m short of its rim
  for (; n + lead < 14.0; n += 0.125) lines.add({n + lead, 0.0}, {n + lead, 0.0}, 2.5);
  for (int k = 0; k < 40; ++k, n += 0.125) lines.add({n + lead + 2.35, 0.0}, {n + lead, 0.0}, 3.0);
  const LineProfile::Shadow over_it = lines.shadow_below({15.0, 0.3});
  REQUIRE(over_it.found);
  CHECK(over_it.far_ground_d == Approx(3.0));
  CHECK(over_it.drop_m == Approx(0.5));
  // The rim lies between the last line on the platform (seen at 13.99) and
  // where the next would have met the platform (14.11): half way.
  CHECK(lines.shadow_below({14.1, 0.0}).found);
  CHECK_FALSE(lines.shadow_below({14.0, 0.0}).found);
  CHECK_FALSE(lines.shadow_below({13.0, 0.0}).found);  // on the platform
  CHECK_FALSE(lines.shadow_below({17.0, 0.0}).found);  // beyond the shadow, seen ground
  CHECK_FALSE(lines.shadow_below({15.0, 3.0}).found);  // off its track
}

TEST_CASE("line profile: one stray line is no shadow, nor is a step up") {
  LineProfile stray, up;
  for (int k = 0; k < 40; ++k) {
    const double n = 0.125 * k;
    stray.add({n + (k == 20 ? 1.0 : 0.0), 0.0}, {n, 0.0}, k == 20 ? 3.5 : 3.0);
    up.add({n + (k >= 20 ? 1.0 : 0.0), 0.0}, {n, 0.0}, k >= 20 ? 2.5 : 3.0);  // the far side higher
  }
  CHECK_FALSE(stray.shadow_below({2.8, 0.0}).found);
  CHECK_FALSE(up.shadow_below({2.8, 0.0}).found);
}

TEST_CASE("line profile: a line that straddles the rim does not hide the shadow") {
  LineProfile lines;
  const double lead = 11.8;
  double n = 0.0;
  for (; n + lead < 14.0; n += 0.1) lines.add({n + lead, 0.0}, {n + lead, 0.0}, 2.5);
  lines.add({n + lead + 0.6, 0.0}, {n + lead, 0.0}, 2.6);  // part on the rim, part beyond
  n += 0.1;
  for (int k = 0; k < 20; ++k, n += 0.1) lines.add({n + lead + 2.35, 0.0}, {n + lead, 0.0}, 3.0);
  const LineProfile::Shadow s = lines.shadow_below({15.5, 0.0});
  REQUIRE(s.found);
  CHECK(s.far_ground_d == Approx(3.0));
}
