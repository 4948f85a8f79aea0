// The sliding-window estimator on synthetic feature tracks (no rendering): it follows the
// truth from a ground-truth start, keeps going when one of two cameras goes dark, resets
// with a reason on failures, rejects bad input, estimates a time offset.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>

#include "estimator/synthetic_vio.hpp"
#include "mcvio/estimator/estimator.hpp"
#include "mcvio/estimator/feature_manager.hpp"
#include "mcvio/estimator/initialization/initializer.hpp"
#include "mcvio/eval/trajectory_eval.hpp"
#include "test_support.hpp"

using namespace mcvio;

namespace {

struct RunResult {
  Trajectory estimate;
  std::vector<EstimatorFrameResult> frames;
  std::vector<std::string> failures;
  std::vector<ImuRateState> propagated;
  double ate = 0;
};

std::optional<Initialization> truthAt(const std::vector<GroundTruthState>& truth, Timestamp t) {
  // The synthetic truth is at the IMU samples; frames fall on samples (20 Hz in 200 Hz).
  for (const auto& s : truth)
    if (std::llabs(s.t - t) < fromMillis(0.5)) {
      Initialization i;
      i.state = {t, s.T_world_body, s.v_world, s.bias_accel, s.bias_gyro};
      i.source = "groundtruth";
      return i;
    }
  return std::nullopt;
}

// No IMU samples in (from, to) seconds after the first frame.
test::SyntheticVio withImuGap(double duration_s, double from = 3.0, double to = 3.3) {
  test::SyntheticVioOptions o;
  o.duration_s = duration_s;
  auto data = test::makeSyntheticVio(o);
  const Timestamp t0 = data.frames.front().t;
  std::erase_if(data.imu, [&](const ImuSample& s) {
    const double t = toSeconds(s.t - t0);
    return t > from && t < to;
  });
  return data;
}

// Feeds the whole sequence; the start from the truth unless `init` is given.
RunResult run(const test::SyntheticVio& data, Estimator& est, InitSource init = {}) {
  RunResult r;
  if (init)
    est.setInitSource(std::move(init));
  else
    est.setInitSource([&](Timestamp t, const FrontendFrame&, const std::deque<ImuSample>&) { return truthAt(data.truth, t); });
  std::size_t i = 0;
  for (const auto& f : data.frames) {
    while (i < data.imu.size() && data.imu[i].t <= f.t)
      if (auto s = est.addImu(data.imu[i++])) r.propagated.push_back(*s);
    const auto res = est.addFrame(f);
    r.frames.push_back(res);
    if (!res.failure.empty()) r.failures.push_back(res.failure);
    if (res.initialized) r.estimate.push_back({res.state.t, res.state.T_world_body});
  }
  Trajectory gt;
  for (const auto& s : data.truth) gt.push_back({s.t, s.T_world_body});
  r.ate = eval::evaluate(gt, r.estimate, eval::Alignment::PosYaw, eval::Association::Evo, 0.001, {}).ate.trans.rmse;
  return r;
}

// The index of the frame where the estimator first started.
std::size_t firstStart(const RunResult& r) {
  const auto it =
      std::find_if(r.frames.begin(), r.frames.end(), [](const EstimatorFrameResult& f) { return f.just_initialized; });
  return static_cast<std::size_t>(it - r.frames.begin());
}

// How many frames' solves went on to convergence (estimator.settle_error_px).
std::size_t settledFrames(const RunResult& r) {
  return static_cast<std::size_t>(
      std::count_if(r.frames.begin(), r.frames.end(), [](const EstimatorFrameResult& f) { return f.settled; }));
}

// Synthetic tracks on the real IMU of EuRoC V1_01, whose drone stands for its first 5 s, with
// a real tracker's error: 0.5 px that changes little from frame to frame (correlation 0.95).
test::SyntheticVioOptions standingV101(std::uint64_t seed, double duration_s) {
  test::SyntheticVioOptions o;
  o.scenario = "euroc-v101-real-imu";
  o.duration_s = duration_s;
  o.seed = seed;
  o.noise_correlation = 0.95;
  return o;
}

}  // namespace

TEST(Triangulation, IntersectsExactRaysAndRejectsParallelOnes) {
  const Vec3 X(0.3, -0.2, 4.0);
  std::vector<Pose> poses = {Pose(so3::expQuat(Vec3(0.01, 0.02, 0)), Vec3(0, 0, 0)),
                             Pose(so3::expQuat(Vec3(0, -0.03, 0.01)), Vec3(0.2, 0, 0)),
                             Pose(so3::expQuat(Vec3(0.02, 0, 0.02)), Vec3(0.1, 0.1, 0.05))};
  std::vector<Vec3> b;
  for (const auto& T : poses) b.push_back((T.inverse() * X).normalized());
  const auto Y = triangulateRays(poses, b);
  ASSERT_TRUE(Y);
  EXPECT_LT((*Y - X).norm(), 1e-9);
  // All rays from one centre: no depth information.
  std::vector<Pose> same(3, Pose());
  std::vector<Vec3> rays(3, X.normalized());
  EXPECT_FALSE(triangulateRays(same, rays));
}

TEST(FeatureManager, RehostingKeepsTheWorldPoint) {
  FeatureManager fm;
  const Vec3 X(1.0, 0.5, 5.0);
  std::map<std::uint64_t, Pose> poses = {{1, Pose()}, {2, Pose(Quat::Identity(), Vec3(0.3, 0, 0))},
                                         {3, Pose(so3::expQuat(Vec3(0, 0.1, 0)), Vec3(0.6, 0, 0.1))}};
  const CameraPoseFn pose = [&](std::uint64_t f, int) { return poses.at(f); };
  for (std::uint64_t f = 1; f <= 3; ++f) fm.add(f, 0, 7, (poses[f].inverse() * X).normalized(), Vec2::Zero(), fromSeconds(0.05 * f));
  FeatureManager::Limits lim;
  EXPECT_EQ(fm.triangulate(pose, lim), 1);
  Landmark& l = fm.landmarks().at(7);
  EXPECT_LT((fm.worldPoint(l, pose) - X).norm(), 1e-9);
  // Bearing velocity from consecutive observations.
  EXPECT_GT(l.obs[1].velocity.norm(), 0.0);
  fm.removeFrame(1, pose);
  ASSERT_EQ(l.obs.size(), 2u);
  EXPECT_EQ(l.obs.front().frame, 2u);
  EXPECT_LT((fm.worldPoint(l, pose) - X).norm(), 1e-9);
  fm.removeFrame(2, pose);
  fm.removeFrame(3, pose);
  EXPECT_TRUE(fm.landmarks().empty());
}

// Keyframes are spaced by the camera with the most parallax: a second camera whose scene is
// infinitely far (no parallax at all) must not hold them back. With the mean over all
// landmarks it halved the parallax and so the keyframes.
TEST(Estimator, KeyframesFollowTheCameraWithTheMostParallax) {
  auto keyframes = [](int camera_at_infinity) {
    test::SyntheticVioOptions o;
    o.duration_s = 12.0;
    o.camera_at_infinity = camera_at_infinity;
    const auto data = test::makeSyntheticVio(o);
    Estimator est(data.config, {});
    const auto r = run(data, est);
    int n = 0;
    for (const auto& f : r.frames) n += f.keyframe;
    return n;
  };
  const int both = keyframes(-1), one_far = keyframes(1);
  EXPECT_GT(both, 15);
  EXPECT_GE(one_far, 0.8 * both) << both << " keyframes with both cameras near, " << one_far << " with camera 1's scene at infinity";
}

TEST(Estimator, FollowsTheTruthWithTwoCamerasFromAGroundTruthStart) {
  test::SyntheticVioOptions o;
  const auto data = test::makeSyntheticVio(o);
  Estimator est(data.config, {});
  const auto r = run(data, est);
  EXPECT_TRUE(r.failures.empty()) << r.failures.front();
  EXPECT_EQ(r.estimate.size(), data.frames.size());
  // 0.5 px noise on ~300 tracks at 2-6 m: a few millimetres per keyframe, growing as a
  // random walk in the unobservable position and yaw; 20 s and a 26 m path give ~1-2 cm.
  // The bound leaves a factor of ~3 over the measured value.
  EXPECT_LT(r.ate, 0.05);
  // The synthesized IMU fits its trajectory, so one step a frame fits the newest frame too:
  // no solve needs to go on to convergence (estimator.settle_error_px).
  EXPECT_EQ(settledFrames(r), 0u);
  // The IMU-rate output follows as well: between frames it is the newest estimate carried
  // 50 ms at most on the IMU (biases known: well under a millimetre more than the estimate's
  // own error), never flagged as dead reckoning.
  ASSERT_GT(r.propagated.size(), data.frames.size() * 5);
  for (const auto& s : r.propagated) {
    ASSERT_FALSE(s.dead_reckoned);
    const auto truth = truthAt(data.truth, s.state.t);
    ASSERT_TRUE(truth.has_value());
    EXPECT_LT((s.state.T_world_body.p() - truth->state.T_world_body.p()).norm(), 0.05);
  }
  // Keyframes are a fraction of the frames (parallax threshold), and the window slides.
  int keyframes = 0;
  for (const auto& f : r.frames) keyframes += f.keyframe;
  EXPECT_GT(keyframes, 20);
  EXPECT_LT(keyframes, static_cast<int>(data.frames.size()));
  EXPECT_FALSE(est.takeFinalizedKeyframes().empty());
  EXPECT_FALSE(est.takeFinalizedPoints().empty());
}

TEST(Estimator, OneCameraDarkForTenSecondsDoesNotStopATwoCameraRun) {
  test::SyntheticVioOptions o;
  o.camera_on = [](int c, double t) { return !(c == 1 && t >= 5.0 && t < 15.0); };
  const auto data = test::makeSyntheticVio(o);
  Estimator est(data.config, {});
  const auto r = run(data, est);
  EXPECT_TRUE(r.failures.empty()) << r.failures.front();
  EXPECT_EQ(r.estimate.size(), data.frames.size());
  EXPECT_LT(r.ate, 0.08);
  // While cam1 is dark it tracks nothing, and cam0 carries the estimate.
  const auto& mid = r.frames[200];
  ASSERT_EQ(mid.tracked.size(), 2u);
  EXPECT_EQ(mid.tracked[1], 0);
  EXPECT_GT(mid.tracked[0], 30);
}

TEST(Estimator, AllCamerasBlindResetsWithItsReasonAndReinitialises) {
  test::SyntheticVioOptions o;
  o.duration_s = 14.0;
  o.camera_on = [](int, double t) { return !(t >= 4.0 && t < 9.0); };
  const auto data = test::makeSyntheticVio(o);
  Estimator est(data.config, {});
  const auto r = run(data, est);
  ASSERT_EQ(r.failures.size(), 1u);
  EXPECT_NE(r.failures[0].find("tracked landmarks in every camera"), std::string::npos) << r.failures[0];
  EXPECT_EQ(est.resets(), 1);
  // The reset comes after max_blind_time_s (3 s) of blindness, and a new start follows
  // when images come back (the ground truth is asked again).
  int fail_frame = -1, reinit_frame = -1;
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    if (!r.frames[k].failure.empty()) fail_frame = static_cast<int>(k);
    if (k > 0 && r.frames[k].just_initialized) reinit_frame = static_cast<int>(k);
  }
  EXPECT_NEAR(fail_frame / 20.0, 4.0 + 3.0, 0.2);
  EXPECT_GT(reinit_frame, fail_frame);
  EXPECT_TRUE(est.initialized());
}

TEST(Estimator, CamerasBackOnTheFrameThatPassesTheBlindLimitDoNotReset) {
  // Both cameras dark from 4 s until 7.05 s, the first frame more than max_blind_time_s (3 s)
  // after the spell began: that frame holds only corners no earlier frame saw. It is given
  // the next frame to track them, which they do: no reset, every frame estimated, and the
  // 3 s carried on the IMU alone cost little (< 5 cm over the 12 s against ~1 cm unbroken).
  test::SyntheticVioOptions o;
  o.duration_s = 12.0;
  o.camera_on = [](int, double t) { return !(t >= 4.0 && t < 7.04); };
  const auto data = test::makeSyntheticVio(o);
  Estimator est(data.config, {});
  const auto r = run(data, est);
  EXPECT_TRUE(r.failures.empty()) << r.failures.front();
  EXPECT_EQ(est.resets(), 0);
  EXPECT_EQ(r.estimate.size(), data.frames.size());
  EXPECT_LT(r.ate, 0.05);
  // The IMU-rate output is flagged as dead reckoning from the first blind frame (4 s) until
  // the frame whose tracks count again (the second after 7.04 s), and only then.
  std::size_t flagged = 0;
  for (const auto& s : r.propagated) {
    const double t = toSeconds(s.state.t - data.frames.front().t);
    if (t <= 4.0 || t > 7.15) {
      EXPECT_FALSE(s.dead_reckoned) << t;
    }
    if (t > 4.05 && t <= 7.05) {
      EXPECT_TRUE(s.dead_reckoned) << t;
    }
    flagged += s.dead_reckoned;
  }
  EXPECT_NEAR(static_cast<double>(flagged), 200.0 * 3.1, 20.0);
}

TEST(Estimator, ANewStartContinuesWhereTheRigIsNotWhereItWas) {
  // Both cameras dark from 4 to 9 s: the estimator resets after 3 s of blindness (at 7 s)
  // and starts again once they see (at 9 s). The new start comes in a world frame of its own
  // (here the truth turned 1 rad about the vertical and moved 5 m, as an initializer's
  // arbitrary frame); it is moved to continue from the last good estimate carried on the IMU
  // across the 2 s nothing was estimated. The rig flies ~1 m/s: from the last estimate as
  // it was, the new start was 1.6 m off; carried on the IMU (the simulated IMU's noise, its
  // biases known from the window: a few centimetres over 5 s) it lands within 0.15 m and
  // 0.5 deg of heading of where the rig is.
  test::SyntheticVioOptions o;
  o.duration_s = 12.0;
  o.camera_on = [](int, double t) { return !(t >= 4.0 && t < 9.0); };
  const auto data = test::makeSyntheticVio(o);
  Estimator est(data.config, {});
  const Pose other(so3::expQuat(Vec3(0, 0, 1.0)), Vec3(5, -3, 0));
  int starts = 0;
  est.setInitSource([&](Timestamp t, const FrontendFrame& frame, const std::deque<ImuSample>&) -> std::optional<Initialization> {
    std::size_t seen = 0;  // an initializer needs the cameras to see
    for (const auto& c : frame.cameras) seen += c.features.size();
    if (seen < 20) return std::nullopt;
    auto init = truthAt(data.truth, t);
    if (init && starts++ > 0) {
      init->state.T_world_body = other * init->state.T_world_body;
      init->state.v_world = other.q() * init->state.v_world;
      init->source = "test: an arbitrary world frame";
    }
    return init;
  });
  std::size_t i = 0;
  std::optional<EstimatorFrameResult> restart;
  for (const auto& f : data.frames) {
    while (i < data.imu.size() && data.imu[i].t <= f.t) est.addImu(data.imu[i++]);
    const auto r = est.addFrame(f);
    if (r.just_initialized && starts > 1 && !restart) restart = r;
  }
  ASSERT_EQ(est.resets(), 1);
  ASSERT_TRUE(restart.has_value());
  EXPECT_GT(toSeconds(restart->t - data.frames.front().t), 8.9);
  const auto truth = truthAt(data.truth, restart->t);
  ASSERT_TRUE(truth.has_value());
  const Pose& T = restart->state.T_world_body;
  const Pose& G = truth->state.T_world_body;
  EXPECT_LT((T.p() - G.p()).norm(), 0.15);
  const Mat3 R = T.R() * G.R().transpose();
  EXPECT_LT(std::abs(std::atan2(R(1, 0) - R(0, 1), R(0, 0) + R(1, 1))) * 180 / M_PI, 0.5);
  EXPECT_LT((restart->state.v_world - truth->state.v_world).norm(), 0.1);
}

TEST(Estimator, ContinueFromTurnsAStartAboutTheVerticalWhateverTheBodyAxes) {
  // EuRoC's IMU has its x axis up: the heading of that axis is set by the tilt, not by the
  // turn. A start whose first attitude is the earlier estimate's turned by 40 deg about the
  // vertical, with 3 deg of tilt in another direction, is turned back by 40 deg (to the
  // tilt's second-order effect), its history and velocities with it, and its first position
  // put on the earlier estimate's.
  const Quat x_up = Quat::FromTwoVectors(Vec3::UnitX(), Vec3::UnitZ());
  NavState last;
  last.t = fromSeconds(10);
  last.T_world_body = Pose(so3::expQuat(Vec3(0.03, 0.0, 0.0)) * x_up, Vec3(1, 2, 3));
  const double turn = 40 * M_PI / 180;
  Initialization init;
  NavState first;
  first.t = last.t;
  first.T_world_body = Pose(so3::expQuat(Vec3(0, 0, -turn)) * so3::expQuat(Vec3(0.0, 0.03, 0.0)) * x_up, Vec3(-4, 0, 1));
  init.history.push_back({FrontendFrame{}, first});
  init.state = first;
  init.state.t = last.t + fromSeconds(0.5);
  init.state.T_world_body = Pose(first.T_world_body.q(), first.T_world_body.p() + first.T_world_body.q() * Vec3(0, 0, 0.5));
  init.state.v_world = Vec3(1, 0, 0);
  continueFrom(init, last);
  const NavState& moved = init.history.front().second;
  EXPECT_LT((moved.T_world_body.p() - last.T_world_body.p()).norm(), 1e-12);
  const Mat3 R = last.T_world_body.R() * moved.T_world_body.R().transpose();
  EXPECT_LT(std::abs(std::atan2(R(1, 0) - R(0, 1), R(0, 0) + R(1, 1))) * 180 / M_PI, 0.1);
  // The later state keeps its place and velocity relative to the first, turned by 40 deg.
  EXPECT_NEAR((init.state.T_world_body.p() - moved.T_world_body.p()).norm(), 0.5, 1e-12);
  EXPECT_NEAR(std::atan2(init.state.v_world.y(), init.state.v_world.x()), turn, 0.1 * M_PI / 180);
}

TEST(Estimator, ImuGapResetsAndBadStampsAreDropped) {
  // An IMU gap while the cameras see nothing (the features of its frames taken out): nothing
  // can carry the estimate across it, so it resets.
  auto data = withImuGap(6.0);
  const Timestamp t0 = data.frames.front().t;
  for (auto& f : data.frames)
    if (f.t - t0 > fromSeconds(3.0) && f.t - t0 < fromSeconds(3.3))
      for (auto& cf : f.cameras) cf.features.clear();
  Estimator est(data.config, {});
  est.setInitSource([&](Timestamp t, const FrontendFrame&, const std::deque<ImuSample>&) { return truthAt(data.truth, t); });
  std::size_t i = 0;
  std::vector<std::string> failures;
  int dropped = 0, k = 0;
  for (const auto& f : data.frames) {
    while (i < data.imu.size() && data.imu[i].t <= f.t) {
      est.addImu(data.imu[i]);
      // Duplicates and a NaN sample are refused, not integrated.
      if (i % 50 == 0) {
        est.addImu(data.imu[i]);
        ImuSample bad = data.imu[i];
        bad.t += 1;
        bad.gyro.x() = std::numeric_limits<double>::quiet_NaN();
        est.addImu(bad);
      }
      ++i;
    }
    const auto r = est.addFrame(f);
    if (!r.failure.empty()) failures.push_back(r.failure);
    // The same frame again: dropped, nothing estimated from it.
    if (++k % 4 == 0) dropped += !est.addFrame(f).initialized;
  }
  ASSERT_EQ(failures.size(), 1u);
  EXPECT_NE(failures[0].find("IMU gap of 0.100 s before this frame (more than estimator.max_imu_gap_s = 0.05) and too few "
                             "landmarks to bridge it on vision (0 in the best camera"),
            std::string::npos)
      << failures[0];
  EXPECT_EQ(dropped, static_cast<int>(data.frames.size()) / 4);
  EXPECT_TRUE(est.initialized());
}

TEST(Estimator, AnImuGapIsBridgedOnVision) {
  // 0.3 s without IMU samples (a driver's hiccup) while both cameras track: the frames in it
  // rest on vision (their intervals carry the unknown motion's noise), the run goes on without
  // a reset, and the estimate over the gap is as good as the rest of the run.
  const auto data = withImuGap(6.0);
  test::SyntheticVioOptions o;
  o.duration_s = 6.0;
  const auto clean = test::makeSyntheticVio(o);
  Estimator est(data.config, {}), ref_est(clean.config, {});
  const RunResult r = run(data, est), ref = run(clean, ref_est);
  EXPECT_TRUE(r.failures.empty()) << r.failures.front();
  EXPECT_EQ(r.estimate.size(), ref.estimate.size());
  // Frames at 3.05-3.30 s: the first one's 50 ms since the last sample are within
  // estimator.max_imu_gap_s; the other five bridge 0.05 s each (the last one the stretch
  // from 3.25 s to the first sample after the gap, at 3.30 s).
  double bridged = 0;
  int frames = 0;
  for (const auto& f : r.frames) {
    bridged += f.imu_bridged_s;
    frames += f.imu_bridged_s > 0;
  }
  EXPECT_EQ(frames, 5);
  EXPECT_NEAR(bridged, 0.25, 1e-6);
  // Vision places each frame to millimetres (1 px on landmarks a few metres away, ~100 of
  // them); the error over the gap stays at the run's level, well below what the guessed
  // motion alone would allow (1.1 m/s of velocity over 0.3 s).
  EXPECT_LT(r.ate, 2.0 * ref.ate + 0.002);
  const Timestamp t0 = data.frames.front().t;
  double worst = 0;  // started from the truth, so in its frame
  for (const auto& p : r.estimate)
    if (p.t - t0 >= fromSeconds(2.9) && p.t - t0 <= fromSeconds(3.4))
      worst = std::max(worst, (p.pose.p() - truthAt(data.truth, p.t)->state.T_world_body.p()).norm());
  EXPECT_LT(worst, 0.02);
  // Bridging off: the same gap resets.
  Config no_bridge = data.config;
  no_bridge.estimator.max_imu_bridge_s = 0;
  Estimator strict(no_bridge, {});
  const RunResult s = run(data, strict);
  ASSERT_EQ(s.failures.size(), 1u);
  EXPECT_NE(s.failures[0].find("IMU gap of 0.100 s before this frame (more than estimator.max_imu_gap_s = 0.05)"),
            std::string::npos)
      << s.failures[0];
}

TEST(Estimator, AnImuGapLongerThanTheBridgeResets) {
  const auto data = withImuGap(6.0, 3.0, 3.8);
  Estimator est(data.config, {});
  const RunResult r = run(data, est);
  // Held since the sample at 3.0 s, the frame at 3.55 s is 0.55 s past it.
  ASSERT_EQ(r.failures.size(), 1u);
  EXPECT_NE(r.failures[0].find("IMU gap of 0.550 s before this frame (more than estimator.max_imu_bridge_s = 0.5)"),
            std::string::npos)
      << r.failures[0];
  EXPECT_LT(r.ate, 0.05);
}

TEST(Estimator, AnImuGlitchIsDroppedNotIntegrated) {
  // One sample of 1e9 m/s^2 (a bit flip) inserted between two real ones at t = 2 s. Integrated,
  // it is a velocity of ~5e6 m/s, which the IMU prediction carries and the failure test, which
  // compares with that prediction, does not see. Dropped, the run is as accurate as without it.
  test::SyntheticVioOptions o;
  o.duration_s = 4.0;
  const auto clean = test::makeSyntheticVio(o);
  auto data = clean;
  const Timestamp t0 = data.frames.front().t;
  const auto at = std::find_if(data.imu.begin(), data.imu.end(), [&](const ImuSample& s) { return s.t - t0 >= fromSeconds(2.0); });
  ASSERT_NE(at, data.imu.end());
  ImuSample glitch = *at;
  glitch.t += fromMillis(1.0);
  glitch.accel.x() = 1e9;
  data.imu.insert(at + 1, glitch);
  Estimator ref_est(clean.config, {}), est(data.config, {});
  const RunResult ref = run(clean, ref_est), r = run(data, est);
  EXPECT_TRUE(r.failures.empty());
  EXPECT_EQ(r.estimate.size(), ref.estimate.size());
  // The same samples reach the estimator, so the same estimate to rounding.
  EXPECT_NEAR(r.ate, ref.ate, 1e-9);
  EXPECT_LT(r.ate, 0.05);
}

TEST(Estimator, AGlitchWithinTheSensorsRangeIsCaughtWhenVisionIsRejected) {
  // 250 m/s^2 for one sample: within range, so it is integrated (1.25 m/s of velocity that did
  // not happen). The IMU factor outweighs the robust visual factors, and vision is thrown
  // away frame after frame as outliers; without a test for that the estimate ran on dead
  // reckoning with the error for good (1.6 m ATE over 8 s). The share the outlier test
  // rejects (0 of ~250 a frame before, 15-70 % after), pooled over 5 frames, resets the
  // estimator, and the stretch after the reset is as good as an unbroken run.
  test::SyntheticVioOptions o;
  o.duration_s = 8.0;
  auto data = test::makeSyntheticVio(o);
  const Timestamp t0 = data.frames.front().t, t_glitch = t0 + fromSeconds(3.0);
  const auto at = std::find_if(data.imu.begin(), data.imu.end(), [&](const ImuSample& s) { return s.t >= t_glitch; });
  ASSERT_NE(at, data.imu.end());
  at->accel.x() += 250.0;
  Estimator est(data.config, {});
  const RunResult r = run(data, est);
  ASSERT_EQ(r.failures.size(), 1u);
  EXPECT_NE(r.failures[0].find("vision and the IMU disagree"), std::string::npos) << r.failures[0];
  Timestamp t_reset = 0;
  for (const auto& f : r.frames)
    if (!f.failure.empty()) t_reset = f.t;
  EXPECT_GT(t_reset, t_glitch);
  // Within 15 frames: 12 measured. (10 when each frame took one step; a newest frame this
  // far off is now solved to convergence, estimator.settle_error_px, which keeps a little
  // more of vision a frame: 1.3-2.7 px left, the state is off.)
  EXPECT_LE(t_reset, t_glitch + fromSeconds(0.75));
  Trajectory gt, after;
  for (const auto& s : data.truth) gt.push_back({s.t, s.T_world_body});
  for (const auto& p : r.estimate)
    if (p.t > t_reset) after.push_back(p);
  ASSERT_GT(after.size(), 40u);
  EXPECT_LT(eval::evaluate(gt, after, eval::Alignment::PosYaw, eval::Association::Evo, 0.001, {}).ate.trans.rmse, 0.02);
}

TEST(Estimator, AfterAResetTheImuRateOutputIsDeadReckonedAndFlaggedUntilTheNewStart) {
  // Vision goes wrong for 0.5 s from 3 s (each camera's feature ids shuffled: every track
  // jumps to another landmark's pixel) and the estimator resets. The IMU is fine, so the
  // IMU-rate output carries the last good estimate on it, flagged, while the initializer has
  // nothing (here it refuses for `refuse_s` after the reset). The simulated IMU with its
  // biases known adds little; the position's error is the last estimate's (~1 cm, the test
  // above) and its velocity's (~1-2 cm/s) times the time carried (measured: 1.4 cm after
  // 1.5 s, 4.1 cm after 3 s; bound 2 cm + 2 cm/s). After the new start the output is the estimate's again,
  // unflagged. Refused for longer, the output stops max_blind_time_s (3 s) after the last good
  // estimate, and nothing comes until the new start.
  for (const double refuse_s : {1.5, 5.0}) {
    SCOPED_TRACE(refuse_s);
    test::SyntheticVioOptions o;
    o.duration_s = 12.0;
    auto data = test::makeSyntheticVio(o);
    const Timestamp t0 = data.frames.front().t;
    std::mt19937 rng(7);
    for (auto& f : data.frames)
      if (f.t - t0 >= fromSeconds(3.0) && f.t - t0 < fromSeconds(3.5))
        for (auto& cf : f.cameras) {
          std::vector<std::uint64_t> ids;
          for (const auto& x : cf.features) ids.push_back(x.id);
          std::shuffle(ids.begin(), ids.end(), rng);
          for (std::size_t k = 0; k < ids.size(); ++k) cf.features[k].id = ids[k];
        }
    Estimator est(data.config, {});
    std::optional<Timestamp> reset_at, restart_at, last_good;
    est.setInitSource([&](Timestamp t, const FrontendFrame&, const std::deque<ImuSample>&) -> std::optional<Initialization> {
      if (reset_at && t < *reset_at + fromSeconds(refuse_s)) return std::nullopt;
      return truthAt(data.truth, t);
    });
    std::vector<ImuRateState> out;
    std::size_t i = 0;
    for (const auto& f : data.frames) {
      while (i < data.imu.size() && data.imu[i].t <= f.t)
        if (auto s = est.addImu(data.imu[i++])) out.push_back(*s);
      const auto r = est.addFrame(f);
      if (!r.failure.empty()) {
        ASSERT_FALSE(reset_at.has_value()) << r.failure;
        reset_at = r.t;
      } else if (r.initialized && !reset_at) {
        last_good = r.t;
      }
      if (reset_at && r.just_initialized && !restart_at) restart_at = r.t;
    }
    ASSERT_TRUE(reset_at && restart_at && last_good);
    EXPECT_LT(*reset_at, t0 + fromSeconds(3.6));
    std::size_t flagged = 0;
    Timestamp last_flagged = 0;
    for (const auto& s : out) {
      const Timestamp t = s.state.t;
      // Flagged exactly between the reset and the new start; nothing else there.
      if (t > *reset_at && t <= *restart_at) {
        ASSERT_TRUE(s.dead_reckoned) << formatSeconds(t);
      } else {
        ASSERT_FALSE(s.dead_reckoned) << formatSeconds(t);
      }
      if (!s.dead_reckoned) continue;
      ++flagged;
      last_flagged = t;
      const auto truth = truthAt(data.truth, t);
      ASSERT_TRUE(truth.has_value());
      const double dt = toSeconds(t - *last_good);
      EXPECT_LT((s.state.T_world_body.p() - truth->state.T_world_body.p()).norm(), 0.02 + 0.02 * dt) << formatSeconds(t);
      EXPECT_LT((s.state.v_world - truth->state.v_world).norm(), 0.05) << formatSeconds(t);
    }
    const auto carried = toSeconds(last_flagged - *reset_at);
    if (refuse_s < 3.0) {
      // Every IMU sample (200 Hz) from the reset to the new start.
      EXPECT_NEAR(carried, toSeconds(*restart_at - *reset_at), 0.01);
      EXPECT_NEAR(static_cast<double>(flagged), 200.0 * carried, 2.0);
    } else {
      EXPECT_NEAR(toSeconds(last_flagged - *last_good), 3.0, 0.01);
      EXPECT_GT(toSeconds(*restart_at - last_flagged), 1.0);
    }
    // The output goes on after the new start.
    EXPECT_TRUE(std::any_of(out.begin(), out.end(), [&](const ImuRateState& s) { return s.state.t > *restart_at; }));
  }
}

TEST(Estimator, AStandingRigIsNotResetByLandmarksTriangulatedFromNoise) {
  // The first 5 s of EuRoC V1_01, the drone standing on the floor with its rotors running: the
  // real IMU, the tracks synthetic with a real tracker's error (0.5 px, changing little from
  // frame to frame: correlation 0.95), the built-in start (static). With no baseline, the
  // only landmarks with depth are the few that the noise triangulates (3-8 a frame) and
  // the outlier test rejects some of them every frame; pooled over 5 frames, that was more
  // than max_outlier_share of so few, and "vision and the IMU disagree" reset the estimator
  // 2.5 s into the stand (seed 3; the other seeds alike). At rest the zero-velocity factor
  // holds the state, and the test does not apply: no reset, every frame estimated.
  MCVIO_REQUIRE_SHARED(gt_file, "euroc/V1_01_micro/mav0/state_groundtruth_estimate0/data.csv");
  for (const std::uint64_t seed : {2, 3, 5}) {
    SCOPED_TRACE(seed);
    const auto data = test::makeSyntheticVio(standingV101(seed, 5.0));  // the drone takes off at 5.1 s
    Estimator est(data.config, {});
    const RunResult r = run(data, est, makeBuiltinInitSource(data.config, {0, 1}));
    EXPECT_TRUE(r.failures.empty()) << r.failures.front();
    EXPECT_EQ(est.resets(), 0);
    const std::size_t first = firstStart(r);
    ASSERT_GT(first, 0u);
    EXPECT_LT(first, 25u);  // the static start needs its 1 s window
    EXPECT_EQ(r.estimate.size(), data.frames.size() - first);
  }
}

TEST(Estimator, ARigThatStoodTakesOffWithoutAReset) {
  // The first 9 s of V1_01 as above: the stand, the takeoff at 5.1 s, the first metres of
  // flight. A stand made no keyframe (before estimator.max_keyframe_interval_s), and each
  // frame at rest gave way to the next with its zero-velocity factor, so at the takeoff the
  // newest frame was one IMU interval of 4 s from the window's keyframe, with an
  // accelerometer bias that a stand does not show: the velocity went 4 cm/s off within 0.2 s,
  // the few landmarks with depth disagreed, and "vision and the IMU disagree" reset it (these
  // seeds, 6 of 8 in all, 0.25-0.7 s after the stand). The last frame at rest stays as a
  // keyframe: no reset, no blind frame, every frame estimated (with the keyframes every 0.5 s
  // at rest it is at most that far back; without the rule these still passed, 0.1-0.3 cm
  // worse on 5 of 6, with the IMU at its datasheet's noise). The last two (seed, duration) pairs reset 0.1-0.2 s after the takeoff
  // while the failure test still counted the stand's landmarks that the first frames in motion
  // put behind the camera (removeOutliers): 12 of 33 such in 5 frames, over a quarter, and
  // nothing to do with the state.
  MCVIO_REQUIRE_SHARED(gt_file, "euroc/V1_01_micro/mav0/state_groundtruth_estimate0/data.csv");
  using Run = std::pair<std::uint64_t, double>;
  const std::vector<Run> all = {{1, 9.0}, {3, 9.0}, {4, 9.0}, {7, 9.0}, {11, 6.0}, {15, 7.0}};
  // Under the sanitizers two (test_support.hpp): one of the 9 s runs, and the last, shorter kind.
  const std::vector<Run> runs = test::kSanitized ? std::vector<Run>{all.front(), all.back()} : all;
  for (const auto& [seed, duration] : runs) {
    SCOPED_TRACE(seed);
    const auto data = test::makeSyntheticVio(standingV101(seed, duration));
    Estimator est(data.config, {});
    const RunResult r = run(data, est, makeBuiltinInitSource(data.config, {0, 1}));
    EXPECT_TRUE(r.failures.empty()) << r.failures.front();
    EXPECT_EQ(std::count_if(r.frames.begin(), r.frames.end(), [](const EstimatorFrameResult& f) { return f.blind; }),
              0);
    EXPECT_EQ(r.estimate.size(), data.frames.size() - firstStart(r));
    // The takeoff costs nothing beyond what the start does: a start from the truth on the same
    // tracks, 1 s earlier and with no bias unknown, gives 0.8-2.1 cm; this one 0.6-0.75 cm.
    Estimator from_truth(data.config, {});
    const RunResult reference = run(data, from_truth);
    EXPECT_TRUE(reference.failures.empty()) << reference.failures.front();
    EXPECT_LT(r.ate, 2.0 * reference.ate);
  }
}

TEST(Estimator, ANewestFrameTheImuLeftOffIsSolvedToConvergence) {
  // On a real IMU the prediction of each new frame is off by the IMU's error, here the real
  // V1_01 IMU against the smooth trajectory the tracks follow (0.15 m/s^2 typical). The
  // warm-started solve stops when a step changes the window's cost by less than 1 %, and
  // under the robust loss one frame's misfit hardly shows in it: the newest frame's
  // landmarks were left 1-2.7 px off, growing over frames, until the outlier test threw them
  // away. Where the newest frame's median error exceeds estimator.settle_error_px (1 px) the
  // solve goes on to convergence; on 20 s (stand, takeoff, flight), with no limit on the time
  // between keyframes, the ATE is lower on each of six seeds (here seed 5: 2.58 -> 1.65 cm;
  // seed 4: 2.36 -> 2.17). The synthesized IMU of the other tests fits its trajectory, and the
  // rule does not fire there (see FollowsTheTruthWithTwoCamerasFromAGroundTruthStart). The
  // stand's long IMU interval left the takeoff's frames off most: with the default
  // estimator.max_keyframe_interval_s (0.5 s) the same 20 s give 1.86 cm with the rule and
  // without (it fires on 14 frames; seeds 1-6: better on 4, worse on 1, by 0.05 cm at most).
  // And the prediction was off because the IMU was trusted at its datasheet's densities,
  // which its rotors' shaking exceeds 40 times: with the densities from its samples
  // (estimator.imu_noise_from_data, the default) the rule fires on 0-10 frames of these 20 s
  // (seeds 1-6) and the ATE is 1.0-2.1 cm, with it or without to 0.02 cm. This test measures the rule where it
  // matters: no limit, the datasheet's densities.
  MCVIO_REQUIRE_SHARED(gt_file, "euroc/V1_01_micro/mav0/state_groundtruth_estimate0/data.csv");
  auto data = test::makeSyntheticVio(standingV101(5, 20.0));
  data.config.estimator.max_keyframe_interval_s = 0;
  data.config.estimator.imu_noise_from_data = false;
  Config off = data.config;
  off.estimator.settle_error_px = 1e9;
  Estimator with_rule(data.config, {}), without(off, {});
  const RunResult r = run(data, with_rule, makeBuiltinInitSource(data.config, {0, 1}));
  const RunResult ref = run(data, without, makeBuiltinInitSource(off, {0, 1}));
  EXPECT_TRUE(r.failures.empty()) << r.failures.front();
  // A few frames of the 400: 39 measured.
  const auto settled = settledFrames(r);
  EXPECT_GT(settled, 10u);
  EXPECT_LT(settled, r.frames.size() / 4);
  EXPECT_EQ(settledFrames(ref), 0u);
  EXPECT_LT(r.ate, 0.8 * ref.ate);
}

TEST(Estimator, AStartAfterAResetContinuesFromTheLastEstimate) {
  // After a reset the initializer's new start has a position and yaw of its own (here: the
  // truth turned by 1 rad about gravity and moved 10 m). It is moved to continue from the last
  // estimate that passed the failure tests, in position and yaw: the output does not jump
  // back to an origin. Roll and pitch stay the start's (gravity's), and the stretch after the
  // reset is as accurate as before it. A ground-truth start is taken as it comes. The reset:
  // an IMU gap of 0.8 s, longer than vision bridges, so the last estimate cannot be carried
  // to the new start on the IMU and is taken as it was.
  auto data = withImuGap(6.0, 3.0, 3.8);
  const Quat turn(Eigen::AngleAxisd(1.0, Vec3::UnitZ()));
  Estimator est(data.config, {});
  int starts = 0;
  est.setInitSource([&](Timestamp t, const FrontendFrame&, const std::deque<ImuSample>&) {
    auto init = truthAt(data.truth, t);
    if (init && starts++ > 0) {
      NavState& s = init->state;
      s.T_world_body = Pose(turn * s.T_world_body.q(), turn * s.T_world_body.p() + Vec3(10, 0, 0));
      s.v_world = turn * s.v_world;
      init->source = "visual-inertial";
    }
    return init;
  });
  std::size_t i = 0;
  std::optional<NavState> before, after;
  Trajectory second;
  bool failed = false;
  for (const auto& f : data.frames) {
    while (i < data.imu.size() && data.imu[i].t <= f.t) est.addImu(data.imu[i++]);
    const auto r = est.addFrame(f);
    if (!r.failure.empty()) failed = true;
    if (!r.initialized) continue;
    if (!failed) before = r.state;
    else if (!after) after = r.state;
    if (failed) second.push_back({r.state.t, r.state.T_world_body});
  }
  ASSERT_EQ(starts, 2);
  ASSERT_TRUE(before && after);
  EXPECT_LT((after->T_world_body.p() - before->T_world_body.p()).norm(), 1e-9);
  // The turn about the vertical between the two attitudes (continueFrom's measure of heading,
  // which does not depend on the body's axes) is none.
  const Mat3 R = before->T_world_body.R() * after->T_world_body.R().transpose();
  EXPECT_NEAR(std::atan2(R(1, 0) - R(0, 1), R(0, 0) + R(1, 1)), 0.0, 1e-9);
  Trajectory gt;
  for (const auto& s : data.truth) gt.push_back({s.t, s.T_world_body});
  EXPECT_LT(eval::evaluate(gt, second, eval::Alignment::PosYaw, eval::Association::Evo, 0.001, {}).ate.trans.rmse, 0.02);
}

TEST(Estimator, FramesPastTheImusEndReset) {
  // The IMU stops at 2 s and the frames go on: each frame's own interval (50 ms) is within
  // estimator.max_imu_gap_s, but the time since the last sample is not. Vision carries the
  // estimate for estimator.max_imu_bridge_s; then it resets once and estimates nothing further.
  test::SyntheticVioOptions o;
  o.duration_s = 4.0;
  auto data = test::makeSyntheticVio(o);
  const Timestamp t0 = data.frames.front().t, t_end = t0 + fromSeconds(2.0);
  std::erase_if(data.imu, [&](const ImuSample& s) { return s.t > t_end; });
  Estimator est(data.config, {});
  const RunResult r = run(data, est);
  ASSERT_EQ(r.failures.size(), 1u);
  EXPECT_NE(r.failures[0].find("IMU gap of 0.550 s"), std::string::npos) << r.failures[0];
  ASSERT_FALSE(r.estimate.empty());
  EXPECT_LE(r.estimate.back().t, t_end + fromSeconds(data.config.estimator.max_imu_bridge_s));
  EXPECT_LT(r.ate, 0.05);
}

TEST(Estimator, EstimatesACameraTimeOffset) {
  test::SyntheticVioOptions o;
  o.duration_s = 12.0;
  // At 0.5 px the estimate comes out 20% low (6.4 ms for 8 ms, also over 30 s; with 0.05 px
  // it is within 1 ms): see docs/estimator.md. The test checks the model at 0.2 px.
  o.pixel_noise = 0.2;
  o.time_offset_s = 0.008;  // the images were taken 8 ms after their stamps
  const auto data = test::makeSyntheticVio(o);
  Config cfg = data.config;
  cfg.estimator.estimate_time_offset = true;
  Estimator est(cfg, {});
  const auto r = run(data, est);
  EXPECT_TRUE(r.failures.empty());
  // Both cameras see the same offset; 8 ms at ~1 rad/s is ~4 px of apparent motion, far
  // above the noise, so the estimate is good to about a millisecond.
  for (double td : est.timeOffsets()) EXPECT_NEAR(td, 0.008, 0.0015);
  EXPECT_LT(r.ate, 0.05);
}

TEST(Estimator, RunsAgainToTheSameBitsWhereverTheHeapPutItsStates) {
  // A run must be reproducible: the same input gives the same estimates to the last bit, in
  // another process or after other work in this one, so that a regression shows as a
  // difference and a failure can be replayed. Sums over the window's variables must therefore
  // not follow their addresses (an ordered set of pointers, Ceres' elimination groups): after
  // other allocations the heap hands out different ones. Three runs, the later two with the
  // heap's free lists and top shuffled, from the builtin start (its bundle adjustment too).
  test::SyntheticVioOptions o;
  o.duration_s = 8.0;
  const auto data = test::makeSyntheticVio(o);
  std::vector<RunResult> runs;
  std::vector<std::unique_ptr<char[]>> ballast;
  std::mt19937 rng(11);
  // Under the sanitizers two runs (test_support.hpp): the heap shuffled once.
  const int n_runs = static_cast<int>(test::sanitizedCount(3, 2));
  for (int k = 0; k < n_runs; ++k) {
    if (k > 0) {
      // Blocks of the sizes the estimator allocates (landmarks, frames, Ceres' blocks), every
      // other one freed again.
      for (int i = 0; i < 4000; ++i) ballast.emplace_back(new char[16 + rng() % 2048]);
      for (std::size_t i = ballast.size() - 4000; i < ballast.size(); i += 2) ballast[i].reset();
    }
    Estimator est(data.config, {});
    runs.push_back(run(data, est, makeBuiltinInitSource(data.config, {0, 1})));
  }
  ASSERT_TRUE(runs[0].failures.empty()) << runs[0].failures.front();
  ASSERT_GT(runs[0].estimate.size(), data.frames.size() / 2);
  const auto bits = [](const NavState& s) {
    std::vector<double> v(s.T_world_body.p().data(), s.T_world_body.p().data() + 3);
    v.insert(v.end(), s.T_world_body.q().coeffs().data(), s.T_world_body.q().coeffs().data() + 4);
    v.insert(v.end(), s.v_world.data(), s.v_world.data() + 3);
    v.insert(v.end(), s.bias_accel.data(), s.bias_accel.data() + 3);
    v.insert(v.end(), s.bias_gyro.data(), s.bias_gyro.data() + 3);
    return v;
  };
  for (int k = 1; k < n_runs; ++k) {
    ASSERT_EQ(runs[k].frames.size(), runs[0].frames.size());
    for (std::size_t i = 0; i < runs[0].frames.size(); ++i) {
      const auto &a = runs[0].frames[i], &b = runs[k].frames[i];
      ASSERT_EQ(a.initialized, b.initialized) << "run " << k << ", frame " << i;
      ASSERT_EQ(a.iterations, b.iterations) << "run " << k << ", frame " << i;
      // Exact: not a tolerance, the same arithmetic in the same order.
      ASSERT_EQ(bits(a.state), bits(b.state)) << "run " << k << ", frame " << i;
    }
  }
}

TEST(Estimator, ALongStandNeitherResetsNorSlowsAndTheTakeoffFollows) {
  // 12 s standing still (a drone on its pad), then the euroc-like figure-eight, eased in over
  // 2 s; the synthesized IMU, tracks with a real tracker's error, 2 % of them ending each
  // frame and replaced, the built-in start (static). A stand has no parallax, and before
  // estimator.max_keyframe_interval_s it made no keyframe: each frame at rest gave way to the
  // next and its IMU interval was re-integrated with it (0.24 ms more per frame for each
  // second stood), and the tracks begun during the stand kept only their newest observation;
  // as the turnover replaced the first keyframe's tracks, every camera counted as blind and
  // the estimator reset 10.5-10.7 s into the stand (seeds 3-5, and the runs from the truth),
  // the stand's estimate wandering 13-19 cm. Now a keyframe comes every 0.5 s.
  const std::vector<std::uint64_t> seeds = {3, 4};
  for (std::size_t k = 0; k < test::sanitizedCount(seeds.size(), 1); ++k) {
    const std::uint64_t seed = seeds[k];
    SCOPED_TRACE(seed);
    test::SyntheticVioOptions o;
    o.stand_s = 12.0;
    o.duration_s = 18.0;
    o.seed = seed;
    o.noise_correlation = 0.95;
    const auto data = test::makeSyntheticVio(o);
    Estimator est(data.config, {});
    const RunResult r = run(data, est, makeBuiltinInitSource(data.config, {0, 1}));
    EXPECT_TRUE(r.failures.empty()) << r.failures.front();
    EXPECT_EQ(est.resets(), 0);
    EXPECT_EQ(std::count_if(r.frames.begin(), r.frames.end(), [](const EstimatorFrameResult& f) { return f.blind; }),
              0);
    EXPECT_EQ(r.estimate.size(), data.frames.size() - firstStart(r));
    // The stand's IMU intervals: one keyframe interval at most, plus the frame that passes it.
    const Timestamp t0 = data.frames.front().t;
    const double limit = data.config.estimator.max_keyframe_interval_s + 1.0 / data.config.cameras[0].rate_hz;
    std::optional<Timestamp> last_key;
    std::optional<Vec3> first;
    double wander = 0;
    for (const auto& f : r.frames) {
      if (!f.initialized || toSeconds(f.t - t0) > o.stand_s) continue;
      if (f.keyframe) {
        if (last_key) {
          EXPECT_LE(toSeconds(f.t - *last_key), limit + 1e-6) << formatSeconds(f.t);
        }
        last_key = f.t;
      }
      if (!first) first = f.state.T_world_body.p();
      wander = std::max(wander, (f.state.T_world_body.p() - *first).norm());
    }
    // The truth stands still; the estimate wandered 1.0 and 2.6 cm (seeds 5, 6: 0.8, 0.7).
    EXPECT_LT(wander, 0.05);
    // The takeoff costs nothing beyond what the start does: the same tracks from a
    // ground-truth start gave 0.66 and 0.65 cm; this one 0.76 and 0.91 cm.
    Estimator from_truth(data.config, {});
    const RunResult reference = run(data, from_truth);
    EXPECT_TRUE(reference.failures.empty()) << reference.failures.front();
    EXPECT_LT(r.ate, 2.0 * reference.ate);
  }
}

TEST(Estimator, TheImusNoiseIsRaisedToWhatItsSamplesShow) {
  // The euroc-like IMU shaken 30 times beyond the densities the config states (white noise, as
  // a drone's rotors add it), a ground-truth start, 12 s. Trusting the datasheet, the IMU
  // factors outweighed vision by 900 in variance: 17.0 cm ATE and a reset. With the densities
  // the samples show (ImuNoiseMeter; estimator.imu_noise_from_data, the default): 3.4 cm, no
  // reset, and the meter reads 31.2 and 29.4 times the stated densities.
  test::SyntheticVioOptions o;
  o.duration_s = 12.0;
  o.imu_noise_scale = 30.0;
  const auto data = test::makeSyntheticVio(o);
  Config trusting = data.config;
  trusting.estimator.imu_noise_from_data = false;
  Estimator est(data.config, {}), datasheet(trusting, {});
  const RunResult r = run(data, est), ref = run(data, datasheet);
  EXPECT_TRUE(r.failures.empty()) << r.failures.front();
  EXPECT_LT(r.ate, 0.5 * ref.ate);
  // The meter's 2 s estimate spreads by ~3 % (tests/imu/test_noise_meter.cpp): 10 %.
  EXPECT_NEAR(r.frames.back().accel_noise_density / (30 * data.config.imu.accel_noise_density), 1.0, 0.1);
  EXPECT_NEAR(r.frames.back().gyro_noise_density / (30 * data.config.imu.gyro_noise_density), 1.0, 0.1);

  // An IMU as its config states: the densities are the configured ones on every frame, so
  // the estimate is the one without the meter to the bit (euroc-like, helmet: bench backend).
  test::SyntheticVioOptions as_stated;
  as_stated.duration_s = 8.0;
  const auto clean = test::makeSyntheticVio(as_stated);
  Estimator plain(clean.config, {});
  const RunResult c = run(clean, plain);
  for (const auto& f : c.frames) {
    if (!f.initialized || f.just_initialized) continue;  // a start has no interval of its own
    ASSERT_EQ(f.accel_noise_density, clean.config.imu.accel_noise_density) << formatSeconds(f.t);
    ASSERT_EQ(f.gyro_noise_density, clean.config.imu.gyro_noise_density) << formatSeconds(f.t);
  }

  // The real V1_01 IMU (its datasheet: 0.002 m/s^2/sqrt(Hz), 0.00017 rad/s/sqrt(Hz); the
  // meter reads 0.030 and 0.0012 as the flight begins) under synthetic tracks, 14 s (stand,
  // takeoff, flight), the built-in start: this seed gives 0.71 cm against 1.91 with the
  // datasheet's densities (the meter's first form, on single samples' differences: 0.92).
  MCVIO_REQUIRE_SHARED(gt_file, "euroc/V1_01_micro/mav0/state_groundtruth_estimate0/data.csv");
  const auto real = test::makeSyntheticVio(standingV101(5, 14.0));
  Config real_trusting = real.config;
  real_trusting.estimator.imu_noise_from_data = false;
  Estimator real_est(real.config, {}), real_datasheet(real_trusting, {});
  const RunResult rr = run(real, real_est, makeBuiltinInitSource(real.config, {0, 1}));
  const RunResult rref = run(real, real_datasheet, makeBuiltinInitSource(real_trusting, {0, 1}));
  EXPECT_TRUE(rr.failures.empty()) << rr.failures.front();
  // 15 times the datasheet's; the model is raised from 1.5 times.
  EXPECT_GT(rr.frames.back().accel_noise_density, 0.015);
  EXPECT_LT(rr.ate, 0.7 * rref.ate);
}
