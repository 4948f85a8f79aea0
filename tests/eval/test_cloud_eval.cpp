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

// The same room with each point's surface normal, as the simulator's map.ply has them.
PointCloud roomWithNormals() {
  PointCloud map = room();
  for (const auto& p : map.points) {
    Vec3 n = Vec3::UnitZ();
    if (p.y() == 0 || p.y() == 3) n = Vec3::UnitY();
    else if (p.x() == 0 || p.x() == 4) n = Vec3::UnitX();
    map.normals.push_back(n);
  }
  return map;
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
  const PointCloud map = roomWithNormals();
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

TEST(CloudEval, ASparselySampledMapRegistersPointsBetweenItsSamples) {
  // A floor sampled every 20 cm, with normals. Points on the surface between the samples are
  // up to 14 cm from every sample, yet 0 from the surface: with a 5 cm cut they all register
  // (before the search reached past the nearest sample's distance, most of them did not),
  // and a point's distance is its height above the floor whatever the sampling.
  PointCloud map;
  for (double x = 0; x <= 4.0 + 1e-9; x += 0.2)
    for (double y = 0; y <= 4.0 + 1e-9; y += 0.2) {
      map.points.emplace_back(x, y, 0);
      map.normals.push_back(Vec3::UnitZ());
    }
  EXPECT_NEAR(mapSpacing(map), 0.2, 1e-9);
  PointCloud cloud;
  std::mt19937 g(3);
  std::uniform_real_distribution<double> u(0.5, 3.5);
  for (int i = 0; i < 500; ++i) cloud.points.emplace_back(u(g), u(g), 0.0);
  const CloudResult on = evaluateCloud(map, cloud, Similarity{}, 0.05, false);
  EXPECT_EQ(on.registered, 500u);
  EXPECT_LT(on.distance.max, 1e-12);
  EXPECT_NEAR(on.search_radius_m, 0.05 + 2 * 0.2, 1e-9);
  // 4 cm above: registered at 4 cm; 6 cm above: beyond the cut.
  PointCloud above;
  for (int i = 0; i < 100; ++i) above.points.emplace_back(u(g), u(g), 0.04);
  for (int i = 0; i < 100; ++i) above.points.emplace_back(u(g), u(g), 0.06);
  const CloudResult r = evaluateCloud(map, above, Similarity{}, 0.05, false);
  EXPECT_EQ(r.registered, 100u);
  EXPECT_NEAR(r.distance.rmse, 0.04, 1e-12);
  // Far from the map (1 m above it), nothing registers, however flat the plane extends.
  PointCloud far;
  far.points.emplace_back(2.0, 2.0, 1.0);
  EXPECT_EQ(evaluateCloud(map, far, Similarity{}, 0.05, false).registered, 0u);
  EXPECT_THROW(evaluateCloud(map, far, Similarity{}, 0.0, false), Error);
}

TEST(CloudEval, ARunsPointsAreAlignedStretchByStretch) {
  // Two stretches of a run that reset at 120 and at 180, each in its own world frame, the
  // stretch between them left out (too few poses): a point is taken into the map by the
  // alignment of the world frame it was estimated in, also one hosted before its stretch's
  // first pose (the initializer's frames, here 190 before a first pose at 200); one hosted
  // in the left-out stretch is counted and left out.
  const PointCloud map = roomWithNormals();
  StretchedEval ev;
  ev.stretches.resize(2);
  ev.stretches[0].from = 0, ev.stretches[0].to = 100, ev.stretches[0].frame_to = 120;
  ev.stretches[1].from = 200, ev.stretches[1].to = 300, ev.stretches[1].frame_from = 180;
  ev.stretches[0].result.ate.align.T = Pose(so3::expQuat(Vec3(0, 0, 0.3)), Vec3(1, 0, 0));
  ev.stretches[1].result.ate.align.T = Pose(so3::expQuat(Vec3(0, 0, -1.2)), Vec3(0, 2, 0.1));
  std::vector<TimedPoint> pts;
  std::mt19937 g(4);
  std::uniform_int_distribution<std::size_t> pick(0, map.points.size() - 1);
  for (int i = 0; i < 300; ++i) {
    const int k = i % 2;
    const Vec3 m = map.points[pick(g)];
    const Timestamp t_host = k ? (i % 3 ? Timestamp(250) : Timestamp(190)) : (i % 3 ? Timestamp(50) : Timestamp(110));
    pts.push_back({t_host, ev.stretches[static_cast<std::size_t>(k)].result.ate.align.T.inverse() * m});
  }
  pts.push_back({150, Vec3(100, 100, 100)});  // in the stretch left out
  const RunCloudResult run = evaluateRunCloud(map, pts, ev, 0.05);
  const CloudResult& r = run.estimated;
  EXPECT_EQ(r.points, 300u);
  EXPECT_EQ(run.unaligned, 1u);
  EXPECT_EQ(r.registered, 300u);
  EXPECT_LT(r.distance.max, 1e-9);
  // One alignment for all: the second stretch's points land elsewhere.
  StretchedEval one = ev;
  one.stretches[1].result.ate.align = one.stretches[0].result.ate.align;
  EXPECT_LT(evaluateRunCloud(map, pts, one, 0.05).estimated.registered, 250u);
  // Both stretches' alignments 2 cm off along a diagonal the room's three wall directions all
  // see: the cloud is off the walls by up to 2 cm, and ICP's one rigid correction takes it back.
  StretchedEval shifted = ev;
  for (auto& st : shifted.stretches) st.result.ate.align.T = Pose(Quat::Identity(), Vec3(0.02, 0.02, 0.02) / std::sqrt(3.0)) * st.result.ate.align.T;
  const RunCloudResult moved = evaluateRunCloud(map, pts, shifted, 0.05);
  EXPECT_GT(moved.estimated.distance.rmse, 0.005);
  EXPECT_LT(moved.after_icp.distance.rmse, 1e-6);
  EXPECT_EQ(moved.unaligned, 1u);
  EXPECT_THROW(evaluateRunCloud(map, {{150, Vec3::Zero()}}, ev, 0.05), Error);
}
