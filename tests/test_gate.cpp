#include <catch2/catch.hpp>

#include "slant/gate.hpp"

using namespace slant;

namespace {
// A box of `hits` points spread over a small vertical pillar footprint at (n, e).
void add_pillar(BoxMerger& m, double n, double e, int hits) {
  for (int i = 0; i < hits; ++i) m.add_point(Eigen::Vector3d(n + 0.01 * (i % 3), e, -0.2 - 0.02 * i));
}
}  // namespace

TEST_CASE("the true gate wins among bumps, a 5 m pair and a low-hit 6 m pair") {
  BoxMerger m;
  m.begin_scan(1);
  add_pillar(m, 0.0, -3.0, 40);   // left pillar (flying north)
  add_pillar(m, 0.0, 3.0, 45);    // right pillar
  add_pillar(m, 10.0, -2.5, 60);  // decoy pair 5 m apart: out of 6 m +- 10 %
  add_pillar(m, 10.0, 2.5, 60);
  add_pillar(m, 5.0, -10.0, 12);  // 6 m apart but below the hit threshold
  add_pillar(m, 5.0, -4.0, 12);
  add_pillar(m, -3.0, -9.0, 30);  // bumps with no partner at 6 m
  add_pillar(m, 20.0, 14.0, 30);
  m.end_scan(Eigen::Vector3d(-10, 0, -3));
  REQUIRE(m.size() == 8);

  GateScorer scorer;
  const Gate& g = scorer.score(m, Eigen::Vector2d(1, 0));
  REQUIRE(g.found);
  CHECK(g.candidates == 1);
  CHECK(g.best.hits == 85);
  CHECK(g.best.left_ned.y() == Approx(-3.0));
  CHECK(g.best.right_ned.y() == Approx(3.0));
  CHECK(g.center_ned.y() == Approx(0.0).margin(1e-9));
  CHECK(g.center_ned.x() == Approx(0.01).margin(0.002));
  CHECK(g.width_m == Approx(6.0).margin(1e-6));
  CHECK(g.passage_ne.x() == Approx(1.0));
  CHECK(g.passage_ne.y() == Approx(0.0).margin(1e-3));  // centroids differ by mm in n

  // Lower the hit threshold: the low pair becomes a candidate, but the most
  // confident candidate is still the true gate.
  GateConfig low;
  low.min_hits = 10;
  GateScorer lenient(low);
  const Gate& g2 = lenient.score(m, Eigen::Vector2d(1, 0));
  CHECK(g2.candidates == 2);
  CHECK(g2.best.hits == 85);
  CHECK(g2.listed[1].hits == 24);
}

TEST_CASE("left and right follow the approach direction") {
  BoxMerger m;
  m.begin_scan(1);
  add_pillar(m, 0.0, -3.0, 30);
  add_pillar(m, 0.0, 3.0, 30);
  m.end_scan(Eigen::Vector3d::Zero());
  GateScorer scorer;
  const Gate& south = scorer.score(m, Eigen::Vector2d(-1, 0.1));  // flying south
  REQUIRE(south.found);
  CHECK(south.best.left_ned.y() == Approx(3.0));  // east is on the left going south
  CHECK(south.passage_ne.x() == Approx(-1.0));
}

TEST_CASE("6 m +- 10 % bounds are inclusive of 5.4 and 6.6, not beyond") {
  for (const auto& [spacing, expect] : {std::pair{5.45, true}, std::pair{6.55, true},
                                        std::pair{5.3, false}, std::pair{6.7, false}}) {
    BoxMerger m;
    m.begin_scan(1);
    add_pillar(m, 0.0, 0.0, 25);
    add_pillar(m, 0.0, spacing, 25);
    m.end_scan(Eigen::Vector3d::Zero());
    GateScorer scorer;
    INFO("spacing " << spacing);
    CHECK(scorer.score(m, Eigen::Vector2d(1, 0)).found == expect);
  }
}

TEST_CASE("no strong boxes, no gate") {
  BoxMerger m;
  m.begin_scan(1);
  add_pillar(m, 0.0, -3.0, 19);
  add_pillar(m, 0.0, 3.0, 19);
  m.end_scan(Eigen::Vector3d::Zero());
  GateScorer scorer;
  const Gate& g = scorer.score(m, Eigen::Vector2d(1, 0));
  CHECK_FALSE(g.found);
  CHECK(g.candidates == 0);
}
