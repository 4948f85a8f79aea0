#include <gtest/gtest.h>

#include <random>

#include "mcvio/core/error.hpp"
#include "mcvio/eval/cloud_eval.hpp"

using namespace mcvio;
using namespace mcvio::eval;

namespace {

// A "room": points on five planes, 2 cm apart.
PointCloud room() {
  PointCloud c;
  for (double a = 0; a <= 4; a += 0.02)
    for (double b = 0; b <= 3; b += 0.02) {
      c.points.emplace_back(a, b, 0);
      c.points.emplace_back(a, 0, b);
      c.points.emplace_back(0, a * 0.75, b);
      c.points.emplace_back(a, 3, b);
      c.points.emplace_back(4, a * 0.75, b);
    }
  return c;
}

}  // namespace

TEST(CloudEval, AlignedNoisyCloudGivesTheNoise) {
  const PointCloud map = room();
  std::mt19937 g(1);
  std::normal_distribution<double> n(0, 0.01);
  std::uniform_int_distribution<std::size_t> pick(0, map.points.size() - 1);
  // The estimate lives in its own frame: cloud = T^-1 (map point + noise) / s, and the
  // trajectory alignment gives back (s, T).
  Similarity T;
  T.T = Pose(so3::expQuat(Vec3(0.1, -0.2, 0.7)), Vec3(1, 2, -0.5));
  T.scale = 1.7;
  PointCloud cloud;
  for (int i = 0; i < 2000; ++i) {
    const Vec3 p = map.points[pick(g)] + Vec3(n(g), n(g), n(g));
    cloud.points.push_back(T.T.inverse() * p / T.scale);
  }
  // Outliers far from any surface are not registered.
  for (int i = 0; i < 50; ++i) cloud.points.push_back(T.T.inverse() * Vec3(2, 1.5, 1.5 + 0.01 * i) / T.scale);
  const CloudResult r = evaluateCloud(map, cloud, T, 0.1, false);
  EXPECT_EQ(r.points, 2050u);
  EXPECT_EQ(r.registered, 2000u);
  // The distance of a point with 1 cm isotropic noise to the nearest map point on a 2 cm grid:
  // the normal part has variance (1 cm)^2, the in-plane part that of a uniform offset in a
  // 2 cm cell, a^2/6: RMSE sqrt(1e-4 + 0.67e-4) = 1.29 cm (a little less near the corners).
  EXPECT_NEAR(r.distance.rmse, 0.0129, 0.0012);
}

TEST(CloudEval, PointToPlaneWithNormalsAndIcp) {
  // The same room with normals: distances are to the surface, so a cloud of exact surface
  // points (not map points) scores zero, and point-to-plane ICP removes a misalignment.
  PointCloud map = room();
  for (const auto& p : map.points) {
    Vec3 n = Vec3::UnitZ();
    if (p.y() == 0 || p.y() == 3) n = Vec3::UnitY();
    else if (p.x() == 0 || p.x() == 4) n = Vec3::UnitX();
    map.normals.push_back(n);
  }
  PointCloud cloud;
  std::mt19937 g(2);
  std::uniform_real_distribution<double> u(0.2, 2.8);
  for (int i = 0; i < 1500; ++i) {
    cloud.points.emplace_back(u(g), u(g), 0.0);
    cloud.points.emplace_back(u(g), 0.0, u(g));
    cloud.points.emplace_back(0.0, u(g), u(g));
  }
  const CloudResult exact = evaluateCloud(map, cloud, Similarity{}, 0.1, false);
  EXPECT_EQ(exact.registered, cloud.points.size());
  EXPECT_LT(exact.distance.max, 1e-12);
  Similarity off;
  off.T = Pose(so3::expQuat(Vec3(0.005, -0.004, 1.0 * M_PI / 180)), Vec3(0.03, -0.02, 0.01));
  const CloudResult before = evaluateCloud(map, cloud, off, 0.2, false);
  const CloudResult after = evaluateCloud(map, cloud, off, 0.2, true);
  EXPECT_GT(before.distance.rmse, 0.01);
  EXPECT_LT(after.distance.rmse, 1e-4);
}

TEST(CloudEval, PointToPointIcpReducesAMisalignment) {
  const PointCloud map = room();
  PointCloud cloud;
  for (std::size_t i = 0; i < map.points.size(); i += 7) cloud.points.push_back(map.points[i]);
  Similarity off;  // a 3 cm, 1 degree error left by the trajectory alignment
  off.T = Pose(so3::expQuat(Vec3(0, 0, 1.0 * M_PI / 180)), Vec3(0.03, -0.02, 0.01));
  const CloudResult before = evaluateCloud(map, cloud, off, 0.2, false);
  const CloudResult after = evaluateCloud(map, cloud, off, 0.2, true);
  // Without normals, point-to-point ICP on a lattice stops in a local minimum a grid step
  // away along the planes; it must still halve the error.
  EXPECT_GT(before.distance.rmse, 0.01);
  EXPECT_LT(after.distance.rmse, before.distance.rmse / 2);
  EXPECT_GT(after.icp_iterations, 1);
  EXPECT_THROW(evaluateCloud(PointCloud{}, cloud, off, 0.1, false), Error);
}
