#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "mcvio/core/error.hpp"
#include "mcvio/eval/trajectory_eval.hpp"
#include "test_support.hpp"

using namespace mcvio;
using namespace mcvio::eval;

namespace {

// The published figure is printed to 6 decimals: ours must print the same.
void expectPrinted(double ours, double published, const char* what) {
  EXPECT_NEAR(ours, published, 5e-7 + 1e-12) << what << ": " << ours;
  EXPECT_EQ(std::lround(ours * 1e6), std::lround(published * 1e6)) << what;
}

Trajectory wiggly(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  Trajectory t;
  for (int i = 0; i < n; ++i) {
    const double s = 0.05 * i;
    t.push_back({1'000'000'000LL + i * 50'000'000LL,
                 Pose(so3::expQuat(Vec3(0.2 * std::sin(s), 0.1 * std::cos(2 * s), s)),
                      Vec3(3 * std::cos(s), 2 * std::sin(s), 0.5 * std::sin(3 * s)) + 0.001 * Vec3(g(rng), g(rng), g(rng)))});
  }
  return t;
}

Trajectory transformed(const Trajectory& t, const Pose& T, double scale) {
  Trajectory out;
  for (const auto& s : t) out.push_back({s.t, Pose(T.q() * s.pose.q(), scale * (T.R() * s.pose.p()) + T.p())});
  return out;
}

}  // namespace

TEST(Eval, TumFr2DeskMatchesTheTumTool) {
  MCVIO_REQUIRE_SHARED(gt, "eval/tum_fr2_desk/fr2_desk_groundtruth.txt");
  MCVIO_REQUIRE_SHARED(est, "eval/tum_fr2_desk/fr2_desk_ORB.txt");
  const auto r = evaluate(readTrajectory(gt), readTrajectory(est), Alignment::SE3, Association::Tum, 0.02, {});
  EXPECT_EQ(r.ate.pairs, 2223u);
  expectPrinted(r.ate.trans.rmse, 0.008144, "rmse");
  expectPrinted(r.ate.trans.mean, 0.007514, "mean");
  expectPrinted(r.ate.trans.median, 0.007432, "median");
  expectPrinted(r.ate.trans.std, 0.003140, "std");
  expectPrinted(r.ate.trans.min, 0.000332, "min");
  expectPrinted(r.ate.trans.max, 0.024329, "max");
}

TEST(Eval, TumFr2DeskMatchesEvo) {
  MCVIO_REQUIRE_SHARED(gt, "eval/tum_fr2_desk/fr2_desk_groundtruth.txt");
  MCVIO_REQUIRE_SHARED(est, "eval/tum_fr2_desk/fr2_desk_ORB.txt");
  const auto r = evaluate(readTrajectory(gt), readTrajectory(est), Alignment::SE3, Association::Evo, 0.01, {});
  expectPrinted(r.ate.trans.rmse, 0.008119, "rmse");
  expectPrinted(r.ate.trans.mean, 0.007492, "mean");
  expectPrinted(r.ate.trans.median, 0.007415, "median");
  expectPrinted(r.ate.trans.std, 0.003129, "std");
  expectPrinted(r.ate.trans.min, 0.000350, "min");
  expectPrinted(r.ate.trans.max, 0.024300, "max");
}

TEST(Eval, AlignmentsRecoverKnownTransforms) {
  const Trajectory gt = wiggly(300, 1);
  const Pose T(so3::expQuat(Vec3(0.3, -0.2, 1.1)), Vec3(4, -2, 7));
  // SE(3): exact recovery, zero error.
  auto r = evaluate(gt, transformed(gt, T, 1.0), Alignment::SE3, Association::Evo, 0.01, {});
  EXPECT_LT(r.ate.trans.max, 1e-9);
  EXPECT_LT(r.ate.rot_deg.max, 1e-6);
  EXPECT_LT((r.ate.align.T.inverse().matrix() - T.matrix()).norm(), 1e-9);
  // Sim(3): the scale as well.
  r = evaluate(gt, transformed(gt, T, 2.5), Alignment::Sim3, Association::Evo, 0.01, {});
  EXPECT_NEAR(r.ate.align.scale, 1 / 2.5, 1e-12);
  EXPECT_LT(r.ate.trans.max, 1e-9);
  // posyaw: a yaw-only transform is recovered exactly; SE(3) would also fit it, but posyaw
  // must not fit a roll: the error stays.
  const Pose Tyaw(so3::expQuat(Vec3(0, 0, 0.7)), Vec3(1, 2, 3));
  r = evaluate(gt, transformed(gt, Tyaw, 1.0), Alignment::PosYaw, Association::Evo, 0.01, {});
  EXPECT_LT(r.ate.trans.max, 1e-9);
  EXPECT_LT((r.ate.align.T.inverse().matrix() - Tyaw.matrix()).norm(), 1e-9);
  const Pose Troll(so3::expQuat(Vec3(0.2, 0, 0.7)), Vec3(1, 2, 3));
  EXPECT_GT(evaluate(gt, transformed(gt, Troll, 1.0), Alignment::PosYaw, Association::Evo, 0.01, {}).ate.trans.rmse, 0.05);
  // none: raw differences.
  EXPECT_NEAR(evaluate(gt, transformed(gt, Pose(Quat::Identity(), Vec3(0, 0, 1)), 1.0), Alignment::None, Association::Evo, 0.01, {})
                  .ate.trans.mean,
              1.0, 1e-12);
}

TEST(Eval, RpeFollowsTheEstimatesPath) {
  // A straight 20 m path sampled every 0.1 m; the estimate is 1% too long: over segments of
  // 2 m the translation error is 2 cm. Segment ends are recorded where the accumulated
  // estimate path reaches the length (evo).
  Trajectory gt, est;
  for (int i = 0; i <= 200; ++i) {
    gt.push_back({i * 10'000'000LL, Pose(Quat::Identity(), Vec3(0.1 * i, 0, 0))});
    est.push_back({i * 10'000'000LL, Pose(Quat::Identity(), Vec3(0.101 * i, 0, 0))});
  }
  const auto r = evaluate(gt, est, Alignment::None, Association::Evo, 0.001, {2.0});
  ASSERT_EQ(r.rpe.size(), 1u);
  // The 2 m threshold is crossed every 20 steps (0.101 * 20 = 2.02 m): 10 ends, 9 pairs.
  EXPECT_EQ(r.rpe[0].pairs, 9u);
  EXPECT_NEAR(r.rpe[0].trans.mean, 0.02, 1e-9);
  EXPECT_NEAR(r.rpe[0].rot_deg.max, 0.0, 1e-9);
}

TEST(Eval, AssociationModes) {
  Trajectory gt, est;
  for (int i = 0; i < 10; ++i) gt.push_back({i * 100'000'000LL, Pose()});
  // est at +4 ms, and a duplicate near gt[3].
  for (int i = 0; i < 10; ++i) est.push_back({i * 100'000'000LL + 4'000'000LL, Pose()});
  est.insert(est.begin() + 4, {300'000'000LL + 5'000'000LL, Pose()});
  const auto evo = associate(gt, est, Association::Evo, 0.01);  // gt is shorter: each gt stamp
  EXPECT_EQ(evo.size(), 10u);
  const auto tum = associate(gt, est, Association::Tum, 0.02);
  EXPECT_EQ(tum.size(), 10u);  // unique pairs
  const auto none = associate(gt, est, Association::Evo, 0.001);
  EXPECT_TRUE(none.empty());
  EXPECT_EQ(associate(gt, est, Association::Index, 0).size(), 10u);
  EXPECT_THROW(evaluate(gt, est, Alignment::SE3, Association::Evo, 0.001, {}), Error);
  // numpy statistics.
  const Stats s = computeStats({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
}

TEST(Eval, KittiByIndex) {
  MCVIO_REQUIRE_SHARED(gt_file, "eval/kitti_00/KITTI_00_gt.txt");
  MCVIO_REQUIRE_SHARED(est_file, "eval/kitti_00/KITTI_00_ORB.txt");
  EXPECT_EQ(detectTrajectoryFormat(gt_file), TrajectoryFormat::Kitti);
  const Trajectory gt = readTrajectory(gt_file), est = readTrajectory(est_file);
  EXPECT_EQ(gt.size(), est.size());
  const auto r = evaluate(gt, est, Alignment::SE3, Association::Index, 0, {100.0});
  EXPECT_EQ(r.ate.pairs, gt.size());
  // ORB-SLAM on KITTI 00 (3.7 km, loop closures): metres of error, not kilometres, not zero.
  EXPECT_GT(r.ate.trans.rmse, 0.1);
  EXPECT_LT(r.ate.trans.rmse, 50.0);
  EXPECT_GT(r.rpe[0].pairs, 10u);
}

TEST(Eval, StretchesBetweenResetsAreAlignedEachOnItsOwn) {
  // An estimate that reset once: its first 60 poses in one world frame, the rest in another
  // (a yaw of 90 deg and 5 m apart), each with its own noise. One alignment measures the
  // distance between the frames; per stretch, each recovers its own transform exactly and the
  // pooled statistics are those of the two stretches' errors together.
  const Trajectory gt = wiggly(120, 1);
  const Trajectory noisy = wiggly(120, 2);  // the same path, other noise: errors ~1.7 mm
  const Pose A(so3::expQuat(Vec3(0, 0, 0.3)), Vec3(1, 2, 0)), B(so3::expQuat(Vec3(0, 0, M_PI / 2)), Vec3(-4, 3, 0));
  Trajectory est = transformed(Trajectory(noisy.begin(), noisy.begin() + 60), A, 1.0);
  const Trajectory second = transformed(Trajectory(noisy.begin() + 60, noisy.end()), B, 1.0);
  est.insert(est.end(), second.begin(), second.end());
  const Timestamp reset = noisy[60].t;  // the failed frame itself is not estimated; here it is the first of the second stretch
  const auto one = evaluate(gt, est, Alignment::PosYaw, Association::Evo, 0.001, {});
  EXPECT_GT(one.ate.trans.rmse, 1.0);
  const auto st = evaluateStretches(gt, est, {reset}, Alignment::PosYaw, Association::Evo, 0.001, {1.0});
  ASSERT_EQ(st.stretches.size(), 2u);
  EXPECT_EQ(st.stretches[0].from, gt[0].t);
  EXPECT_EQ(st.stretches[0].to, gt[59].t);
  EXPECT_EQ(st.stretches[1].from, gt[60].t);
  // Their world frames meet at the reset: a landmark hosted before the second stretch's first
  // pose but after the reset (the initializer's frames) is in the second.
  EXPECT_EQ(st.stretches[0].frame_from, std::numeric_limits<Timestamp>::min());
  EXPECT_EQ(st.stretches[0].frame_to, reset);
  EXPECT_EQ(st.stretches[1].frame_from, reset);
  EXPECT_EQ(st.stretches[1].frame_to, std::numeric_limits<Timestamp>::max());
  EXPECT_EQ(stretchAt(st.stretches, gt[0].t - 1000), &st.stretches[0]);
  EXPECT_EQ(stretchAt(st.stretches, reset - 1), &st.stretches[0]);
  EXPECT_EQ(stretchAt(st.stretches, reset), &st.stretches[1]);
  const auto a = evaluate(gt, Trajectory(noisy.begin(), noisy.begin() + 60), Alignment::PosYaw, Association::Evo, 0.001, {1.0});
  const auto b = evaluate(gt, Trajectory(noisy.begin() + 60, noisy.end()), Alignment::PosYaw, Association::Evo, 0.001, {1.0});
  // Each stretch as if it had been evaluated alone in the ground truth's frame (to rounding).
  EXPECT_NEAR(st.stretches[0].result.ate.trans.rmse, a.ate.trans.rmse, 1e-9);
  EXPECT_NEAR(st.stretches[1].result.ate.trans.rmse, b.ate.trans.rmse, 1e-9);
  EXPECT_LT(a.ate.trans.rmse, 0.005);
  // Pooled: 120 pairs; the RMSE is the pair-weighted quadratic mean of the two.
  EXPECT_EQ(st.pooled.ate.pairs, 120u);
  EXPECT_NEAR(st.pooled.ate.trans.rmse,
              std::sqrt((60 * a.ate.trans.rmse * a.ate.trans.rmse + 60 * b.ate.trans.rmse * b.ate.trans.rmse) / 120), 1e-9);
  EXPECT_NEAR(st.pooled.ate.trans.max, std::max(a.ate.trans.max, b.ate.trans.max), 1e-9);
  ASSERT_EQ(st.pooled.rpe.size(), 1u);
  EXPECT_EQ(st.pooled.rpe[0].pairs, a.rpe[0].pairs + b.rpe[0].pairs);  // no segment spans the reset
  EXPECT_EQ(st.skipped_poses, 0u);
  // A stretch too short to align is left out and counted; with none left it is an error.
  const auto short_tail = evaluateStretches(gt, est, {reset, gt[118].t}, Alignment::PosYaw, Association::Evo, 0.001, {});
  EXPECT_EQ(short_tail.stretches.size(), 2u);
  EXPECT_EQ(short_tail.skipped_poses, 2u);
  EXPECT_EQ(short_tail.stretches[1].frame_to, gt[118].t);
  EXPECT_EQ(stretchAt(short_tail.stretches, gt[119].t), nullptr);
  EXPECT_THROW(evaluateStretches(gt, Trajectory(est.begin(), est.begin() + 2), {}, Alignment::PosYaw, Association::Evo, 0.001, {}),
               Error);
}

TEST(Eval, ResetMarkersAreReadToTheNanosecond) {
  const auto dir = test::tempDir("eval_reset_markers");
  test::writeFile(dir / "t.tum",
                  "# timestamp[s] tx ty tz qx qy qz qw\n1.0 0 0 0 0 0 0 1\n"
                  "# reset at t=1600000006.050000001: IMU gap of 0.055 s before this frame; the poses below are a new start\n"
                  "1600000007.0 0 0 0 0 0 0 1\n# reset at t=1600000008.5: blind\n");
  EXPECT_EQ(readResetMarkers(dir / "t.tum"), (std::vector<Timestamp>{1600000006050000001LL, 1600000008500000000LL}));
  test::writeFile(dir / "plain.tum", "# timestamp[s] tx ty tz qx qy qz qw\n1.0 0 0 0 0 0 0 1\n");
  EXPECT_TRUE(readResetMarkers(dir / "plain.tum").empty());
  std::filesystem::remove_all(dir);
}
