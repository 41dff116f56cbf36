#include <catch2/catch.hpp>

#include "slant/ground.hpp"

using namespace slant;

namespace {
// One scan line across the track at along-track position n on ground z = ground_d.
void add_scan_line(GroundSeparator& g, double n, double ground_d, double slope = 0.0) {
  g.begin_scan();
  for (int i = -40; i <= 40; ++i) {
    const double e = i * 0.25;
    g.add_point(Eigen::Vector3d(n, e, ground_d - slope * n));
  }
}
}  // namespace

TEST_CASE("PCA gives the main direction and centroid of a line of points") {
  PcaAccumulator pca;
  for (int i = 0; i < 11; ++i) pca.add(Eigen::Vector3d(1000.0 + i, 2000.0 + 2.0 * i, 5.0));
  CHECK(pca.centroid().x() == Approx(1005.0));
  CHECK(pca.centroid().y() == Approx(2010.0));
  const Eigen::Vector3d d = pca.main_direction();
  CHECK(std::abs(d.dot(Eigen::Vector3d(1, 2, 0).normalized())) == Approx(1.0).margin(1e-9));
}

TEST_CASE("points 0.05 m above the ground are ground, 0.15 m above are obstacles") {
  GroundSeparator g;
  const double ground_d = 0.0;
  GroundPlane plane;
  for (int k = 0; k < 30; ++k) {
    add_scan_line(g, 14.0 + 0.125 * k, ground_d);
    plane = g.fit(Eigen::Vector3d(0.125 * k, 0, -3));
  }
  REQUIRE(plane.valid);
  CHECK(plane.track_dir_from_support);
  CHECK(plane.up_ned.z() == Approx(-1.0).margin(1e-6));
  const double n = 14.0 + 0.125 * 29;
  for (double e : {-8.0, 0.0, 3.0, 9.5}) {
    CHECK_FALSE(plane.is_obstacle(Eigen::Vector3d(n, e, ground_d - 0.05)));
    CHECK(plane.is_obstacle(Eigen::Vector3d(n, e, ground_d - 0.15)));
    CHECK_FALSE(plane.is_obstacle(Eigen::Vector3d(n, e, ground_d + 0.5)));  // a hole is not an obstacle
  }
  CHECK(plane.height_above(Eigen::Vector3d(n, 0, -1.0)) == Approx(1.0).margin(1e-9));
}

TEST_CASE("the plane follows a slope along the track") {
  GroundSeparator g;
  const double slope = std::tan(5.0 * 3.14159265358979 / 180.0);
  GroundPlane plane;
  for (int k = 0; k < 40; ++k) {
    add_scan_line(g, 14.0 + 0.125 * k, 0.0, slope);
    plane = g.fit(Eigen::Vector3d(0.125 * k, 0, -3));
  }
  REQUIRE(plane.valid);
  const double n = 14.0 + 0.125 * 39;
  // 1 m ahead the ground is 8.7 cm higher: still ground with the plane, though
  // a level plane would have called it an obstacle at 0.1 m lift + 0.05.
  const Eigen::Vector3d ahead(n + 1.0, 0.0, -slope * (n + 1.0) - 0.05);
  CHECK_FALSE(plane.is_obstacle(ahead));
  CHECK(plane.height_above(Eigen::Vector3d(n, 0, -slope * n - 0.15)) == Approx(0.15 * std::cos(5.0 * 3.14159265358979 / 180.0)).margin(1e-6));
}

TEST_CASE("hovering: support points on one spot give a level, bounded plane") {
  GroundConfig config;
  GroundSeparator g(config);
  GroundPlane plane;
  for (int k = 0; k < 2000; ++k) {  // 50 s of hover, far more than the history holds
    add_scan_line(g, 14.0 + 0.001 * (k % 3), 0.0);
    plane = g.fit(Eigen::Vector3d(0, 0, -3));
  }
  REQUIRE(plane.valid);
  CHECK_FALSE(plane.track_dir_from_support);
  CHECK(plane.up_ned.z() == Approx(-1.0).margin(1e-9));
  CHECK(g.support_points_used() <= GroundSeparator::kHistory);
  CHECK(plane.is_obstacle(Eigen::Vector3d(14.0, 2.0, -0.2)));
  CHECK_FALSE(plane.is_obstacle(Eigen::Vector3d(14.0, 2.0, -0.05)));
}

TEST_CASE("g_rt uses at least 20 scans and all of the last 2 m of travel") {
  GroundSeparator g;
  // Slow flight: 0.05 m per scan, so 2 m of travel is 40 scans (> 20).
  for (int k = 0; k < 100; ++k) {
    add_scan_line(g, 14.0 + 0.05 * k, 0.0);
    g.fit(Eigen::Vector3d(0.05 * k, 0, -3));
  }
  CHECK(g.support_points_used() == 41);
  // Fast flight: 0.5 m per scan, so 20 scans cover far more than 2 m.
  GroundSeparator fast;
  for (int k = 0; k < 100; ++k) {
    add_scan_line(fast, 14.0 + 0.5 * k, 0.0);
    fast.fit(Eigen::Vector3d(0.5 * k, 0, -3));
  }
  CHECK(fast.support_points_used() == 20);
}

TEST_CASE("a scan with too few points gives no plane") {
  GroundSeparator g;
  g.begin_scan();
  for (int i = 0; i < 5; ++i) g.add_point(Eigen::Vector3d(10, i, 0));
  CHECK_FALSE(g.fit(Eigen::Vector3d(0, 0, -3)).valid);
}
