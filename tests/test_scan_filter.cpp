// The scan pre-filter: mixed pixels and isolated spurious returns removed by
// the geometry of neighbouring rays, thin real objects kept; and, against the
// simulator's truth, how much of what the realistic scenarios inject it removes.
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include <catch2/catch.hpp>

#include "slant/scan.hpp"
#include "slant/scan_filter.hpp"
#include "slant/sim/scenario.hpp"
#include "slant/sim/simulator.hpp"
#include "slant/sim/world.hpp"

#include "counting_new.hpp"

using slant::Scan;
using slant::ScanFilter;
using slant::ScanFilterConfig;
using Removal = slant::ScanFilter::Removal;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kStepRad = 2.0 * kPi / slant::kStepsPerTurn;

// A full scan (steps 0..1080) with every range `mm`.
std::unique_ptr<Scan> scan_of(std::uint32_t mm) {
  auto s = std::make_unique<Scan>();
  s->first_step = 0;
  s->last_step = slant::kMaxSteps - 1;
  s->count = slant::kMaxSteps;
  for (int i = 0; i < s->count; ++i) s->range_mm[static_cast<std::size_t>(i)] = mm;
  return s;
}

int removed(const ScanFilter& f, int count) {
  int n = 0;
  for (int i = 0; i < count; ++i) n += f.removal(i) != Removal::kKept;
  return n;
}

}  // namespace

TEST_CASE("prefilter: a plain surface and codes pass untouched") {
  auto s = scan_of(14000);
  for (int i = 100; i < 200; ++i) s->range_mm[static_cast<std::size_t>(i)] = 1;  // sky: no object
  s->range_mm[300] = 3;                                                           // a measurement error
  ScanFilter f;
  const Scan& out = f.apply(*s);
  CHECK(removed(f, s->count) == 0);
  CHECK(out.count == s->count);
  CHECK(out.range_mm[150] == 1);
  CHECK(out.range_mm[300] == 3);
  CHECK(out.range_mm[540] == 14000);
}

TEST_CASE("prefilter: a mixed pixel between a pillar and the ground behind is removed") {
  auto s = scan_of(14000);
  for (int i = 530; i < 540; ++i) s->range_mm[static_cast<std::size_t>(i)] = 10000;  // pillar face
  s->range_mm[540] = 12000;                                                          // the veil
  ScanFilter f;
  const Scan& out = f.apply(*s);
  CHECK(f.removal(540) == Removal::kVeil);
  CHECK(out.range_mm[540] == ScanFilter::kRemovedCode);
  CHECK(removed(f, s->count) == 1);
  CHECK(f.stats().veils == 1);
  CHECK(out.range_mm[539] == 10000);
  CHECK(out.range_mm[541] == 14000);
}

TEST_CASE("prefilter: a mixed pixel beside two lost returns is still seen between its neighbours") {
  auto s = scan_of(18000);                                                          // far ground
  for (int i = 541; i < 560; ++i) s->range_mm[static_cast<std::size_t>(i)] = 4700;  // a near object
  s->range_mm[538] = s->range_mm[539] = 1;                                          // lost at grazing
  s->range_mm[540] = 6700;                                                          // the veil
  ScanFilter f;
  f.apply(*s);
  CHECK(f.removal(540) == Removal::kVeil);
  CHECK(removed(f, s->count) == 1);
}

TEST_CASE("prefilter: a return between an edge and the sky goes, unless the scans before saw it there") {
  auto s = scan_of(1);                                                              // sky
  for (int i = 500; i < 540; ++i) s->range_mm[static_cast<std::size_t>(i)] = 3800;  // a near object's edge
  s->range_mm[540] = 12600;                                                         // beside it, then sky
  ScanFilter f;
  f.apply(*s);
  CHECK(f.removal(540) == Removal::kVeil);
  CHECK(removed(f, s->count) == 1);
  // A thin pole 12.6 m away just beside the edge, in every scan: kept from
  // the second scan on, as an isolated return is.
  ScanFilter pole;
  auto first = scan_of(1);
  first->range_mm[540] = 12600;  // seen alone first (sky both sides): removed, and remembered
  pole.apply(*first);
  pole.apply(*s);
  CHECK(pole.removal(540) == Removal::kKept);
}

TEST_CASE("prefilter: two mixed pixels in a row at one edge are both removed") {
  auto s = scan_of(14000);
  for (int i = 500; i < 540; ++i) s->range_mm[static_cast<std::size_t>(i)] = 10000;
  s->range_mm[540] = 11000;
  s->range_mm[541] = 13000;
  ScanFilter f;
  f.apply(*s);
  CHECK(f.removal(540) == Removal::kVeil);
  CHECK(f.removal(541) == Removal::kVeil);
  CHECK(removed(f, s->count) == 2);
}

TEST_CASE("prefilter: ground across the scan line, to 60 deg from the front, is no veil") {
  // Level flight at 3 m, scanner tilted 12 deg: step alpha meets the ground at
  // 3 / (sin 12 cos alpha); the range grows fastest at the sides.
  auto s = scan_of(1);
  const double kappa = 12.0 * kPi / 180.0;
  for (int i = 0; i < s->count; ++i) {
    const double alpha = (i - slant::kFrontStep) * kStepRad;
    const double r = 3.0 / (std::sin(kappa) * std::cos(alpha));
    if (std::cos(alpha) > 0.0 && r < 30.0) s->range_mm[static_cast<std::size_t>(i)] = static_cast<std::uint32_t>(std::lround(r * 1000.0));
  }
  CHECK(s->range_mm[540 + 240] > 20000);  // 60 deg to the side: 28.9 m
  ScanFilter f;
  f.apply(*s);
  CHECK(removed(f, s->count) == 0);
}

TEST_CASE("prefilter: a lone short return is removed, seen again where it was, it is kept") {
  auto s = scan_of(14000);
  s->range_mm[400] = 1200;  // dust
  ScanFilter f;
  f.apply(*s);
  CHECK(f.removal(400) == Removal::kSpurious);
  CHECK(f.stats().spurious == 1);
  // The next scan: dust elsewhere, and a return 2 steps and 5 cm from the last one.
  auto s2 = scan_of(14000);
  s2->range_mm[700] = 800;
  s2->range_mm[402] = 1250;
  const Scan& out = f.apply(*s2);
  CHECK(f.removal(700) == Removal::kSpurious);
  CHECK(f.removal(402) == Removal::kKept);
  CHECK(f.stats().confirmed == 1);
  CHECK(out.range_mm[402] == 1250);
  CHECK(out.range_mm[700] == ScanFilter::kRemovedCode);
}

TEST_CASE("prefilter: a 0.1 m pillar at 25 m (one step) is kept from its second scan on") {
  // 0.1 m at 25 m is 0.23 deg: one step. The aircraft closes in 0.125 m a scan.
  ScanFilter f;
  int kept = 0;
  for (int k = 0; k < 20; ++k) {
    auto s = scan_of(1);  // nothing behind within range
    const int step = 300 + k / 4;  // drifts across the scan as the aircraft moves
    s->range_mm[static_cast<std::size_t>(step)] = static_cast<std::uint32_t>(25000 - 125 * k);
    f.apply(*s);
    if (f.removal(step) == Removal::kKept) ++kept;
    if (k > 0) CHECK(f.removal(step) == Removal::kKept);
  }
  CHECK(kept == 19);
}

TEST_CASE("prefilter: a 1 cm wire at 5 m, hit in one scan of two, is kept once seen") {
  ScanFilter f;
  int hits = 0, kept = 0;
  for (int k = 0; k < 40; ++k) {
    auto s = scan_of(1);
    if (k % 2 == 0) {
      s->range_mm[620] = static_cast<std::uint32_t>(5000 - 60 * k);  // approaching
      f.apply(*s);
      ++hits;
      if (f.removal(620) == Removal::kKept) ++kept;
    } else {
      f.apply(*s);
    }
  }
  CHECK(hits == 20);
  CHECK(kept == 19);  // all but the first sighting
}

TEST_CASE("prefilter: a bracing wire at 13 m, hit in one scan of five, is kept once seen, dust so spaced is not") {
  // A 6 mm wire fills a fifth of the beam at 13 m: between its sightings the
  // aircraft closes 0.6 m and the wire drifts 5 steps across the scan.
  ScanFilter f;
  int hits = 0, kept = 0, dust_kept = 0;
  for (int k = 0; k < 60; ++k) {
    auto s = scan_of(14000);  // the ground behind
    const bool seen = k % 5 == 0;
    const int wire_step = 590 + k, dust_step = 300 + k;
    if (seen) {
      s->range_mm[static_cast<std::size_t>(wire_step)] = static_cast<std::uint32_t>(13000 - 125 * k);
      s->range_mm[static_cast<std::size_t>(dust_step)] = 1500;
    }
    f.apply(*s);
    if (!seen) continue;
    ++hits;
    kept += f.removal(wire_step) == Removal::kKept;
    dust_kept += f.removal(dust_step) == Removal::kKept;
  }
  CHECK(hits == 12);
  CHECK(kept == 11);  // all but the first sighting
  CHECK(dust_kept == 0);  // within a few metres only the scans just before confirm
}

TEST_CASE("prefilter: ground, which never stands out, confirms no short return in front of it") {
  ScanFilter f;
  for (int k = 0; k < 8; ++k) {
    auto s = scan_of(14000);
    s->range_mm[static_cast<std::size_t>(380 + 3 * k)] = 1;  // a lost return now and then: the ground beside it
    f.apply(*s);
  }
  auto s = scan_of(14000);
  s->range_mm[400] = 12500;  // 1.5 m short of the ground: within the widest window of the ground's range
  f.apply(*s);
  CHECK(f.removal(400) == Removal::kSpurious);
}

TEST_CASE("prefilter: with history_scans 0 nothing is confirmed, disabled, the scan is the input") {
  ScanFilterConfig c;
  c.history_scans = 0;
  c.moving_history_scans = 0;
  ScanFilter f(c);
  for (int k = 0; k < 3; ++k) {
    auto s = scan_of(14000);
    s->range_mm[400] = 1200;
    f.apply(*s);
    CHECK(f.removal(400) == Removal::kSpurious);
  }
  c.enabled = false;
  ScanFilter off(c);
  auto s = scan_of(14000);
  s->range_mm[400] = 1200;
  CHECK(&off.apply(*s) == s.get());
  CHECK(removed(off, s->count) == 0);
}

TEST_CASE("prefilter: clustered values (cc 2) use twice the step angle, intensities follow") {
  auto s = std::make_unique<Scan>();
  s->first_step = 0;
  s->cluster = 2;
  s->count = 541;
  s->last_step = 1080;
  s->has_intensity = true;
  for (int i = 0; i < s->count; ++i) {
    s->range_mm[static_cast<std::size_t>(i)] = i < 270 ? 10000 : 14000;
    s->intensity[static_cast<std::size_t>(i)] = 3000;
  }
  s->range_mm[270] = 12000;
  ScanFilter f;
  const Scan& out = f.apply(*s);
  CHECK(f.removal(270) == Removal::kVeil);
  CHECK(removed(f, s->count) == 1);
  CHECK(out.intensity[270] == 0);
  CHECK(out.intensity[269] == 3000);
}

TEST_CASE("prefilter: no heap allocation per scan") {
  ScanFilter f;
  auto s = scan_of(14000);
  s->range_mm[400] = 1200;
  f.apply(*s);
  const std::size_t before = g_allocations.load();
  for (int k = 0; k < 10; ++k) f.apply(*s);
  CHECK(g_allocations.load() == before);
}

// ---------------------------------------------------------------- against the simulator's truth

namespace {

struct Counts {
  int mixed = 0, mixed_left = 0;
  int spurious = 0, spurious_left = 0;
  int object = 0, object_removed = 0;
  int ground = 0, ground_removed = 0;
};

Counts fly_through_filter(const std::string& file) {
  using slant::sim::Simulator;
  using slant::sim::World;
  const slant::sim::Scenario sc = slant::sim::load_scenario(std::string(SLANT_SOURCE_DIR) + "/scenarios/" + file);
  Simulator sim(sc);
  auto sim_scan = std::make_unique<slant::sim::SimScan>();
  slant::sim::SimNav nav{};
  auto scan = std::make_unique<Scan>();
  ScanFilter f;
  Counts c;
  Simulator::Event kind{};
  const int first = sc.sensor.first_step;
  while (sim.next(kind, *sim_scan, nav)) {
    if (kind != Simulator::Event::kScan) continue;
    scan->first_step = first;
    scan->last_step = sc.sensor.last_step;
    scan->count = sc.sensor.last_step - first + 1;
    for (int i = 0; i < scan->count; ++i)
      scan->range_mm[static_cast<std::size_t>(i)] = sim_scan->range_mm[static_cast<std::size_t>(first + i)];
    f.apply(*scan);
    for (int i = 0; i < scan->count; ++i) {
      if (scan->range_mm[static_cast<std::size_t>(i)] < 23) continue;
      const int hit = sim_scan->hit[static_cast<std::size_t>(first + i)];
      const bool gone = f.removal(i) != Removal::kKept;
      if (hit == World::kHitMixed) ++c.mixed, c.mixed_left += !gone;
      else if (hit == World::kHitSpurious) ++c.spurious, c.spurious_left += !gone;
      else if (hit >= 0) ++c.object, c.object_removed += gone;
      else if (hit == World::kHitGround) ++c.ground, c.ground_removed += gone;
    }
  }
  std::printf("prefilter on %s: mixed %d left %d (%.2f %%), spurious %d left %d (%.2f %%), "
              "object points %d removed %d (%.2f %%), ground points %d removed %d (%.3f %%)\n",
              file.c_str(), c.mixed, c.mixed_left, 100.0 * c.mixed_left / std::max(1, c.mixed), c.spurious,
              c.spurious_left, 100.0 * c.spurious_left / std::max(1, c.spurious), c.object, c.object_removed,
              100.0 * c.object_removed / std::max(1, c.object), c.ground, c.ground_removed,
              100.0 * c.ground_removed / std::max(1, c.ground));
  return c;
}

}  // namespace

// Measured figures and the targets they miss are in docs/prefilter.md; these
// bounds hold them with a little room.
TEST_CASE("prefilter: on the realistic flights, what stays of the injected returns and what goes of the real ones") {
  for (const char* file : {"imav2010-real.toml", "imav2010-clutter-real.toml", "rough-real.toml", "heavy-noise-real.toml"}) {
    INFO(file);
    const Counts c = fly_through_filter(file);
    CHECK(c.mixed > 100);
    CHECK(c.spurious > 100);
    CHECK(c.object > 1000);
    CHECK(c.mixed_left <= 0.20 * c.mixed);
    CHECK(c.spurious_left <= 0.05 * c.spurious);
    CHECK(c.object_removed <= 0.02 * c.object);
    CHECK(c.ground_removed <= 0.005 * c.ground);
  }
}

TEST_CASE("prefilter: a removed mixed pixel confirms no isolated return in the next scan") {
  ScanFilter f;
  auto s = scan_of(14000);
  for (int i = 530; i < 540; ++i) s->range_mm[static_cast<std::size_t>(i)] = 10000;
  s->range_mm[540] = 12000;  // the veil
  f.apply(*s);
  REQUIRE(f.removal(540) == Removal::kVeil);
  auto s2 = scan_of(14000);
  s2->range_mm[542] = 12050;  // alone, where only the veil was
  f.apply(*s2);
  CHECK(f.removal(542) == Removal::kSpurious);
  // A return kept in the scan before does confirm it.
  ScanFilter g;
  auto s3 = scan_of(14000);
  s3->range_mm[540] = 12000;
  s3->range_mm[541] = 12010;  // two values: not isolated, kept
  g.apply(*s3);
  REQUIRE(g.removal(540) == Removal::kKept);
  g.apply(*s2);
  CHECK(g.removal(542) == Removal::kKept);
}
