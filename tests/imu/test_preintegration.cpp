#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <deque>
#include <random>

#include "imu/euroc_imu.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/imu/imu_interval.hpp"
#include "mcvio/imu/preintegration.hpp"
#include "mcvio/sim/imu_synth.hpp"
#include "mcvio/sim/trajectory.hpp"

using namespace mcvio;

namespace {

ImuConfig euroc() { return test::eurocImu(); }

struct Motion {
  sim::PoseSpline traj;
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> truth;
};

Motion motion(double rate, const Vec3& ba, const Vec3& bg) {
  sim::TrajectorySpec spec;
  spec.type = "figure-eight";
  spec.size = Vec3(2.5, 1.6, 0.3);
  spec.speed = 1.5;
  Motion m;
  m.traj = sim::makeTrajectory(spec, 0, 4.0);
  sim::ImuSynthOptions o;
  o.noise = false;
  o.rate_hz = rate;
  o.initial_accel_bias = ba;
  o.initial_gyro_bias = bg;
  auto r = sim::synthesizeImu(m.traj, fromSeconds(1.0), fromSeconds(1.5), euroc(), o);
  m.imu = r.samples;
  m.truth = r.truth;
  return m;
}

Preintegration integrate(const std::vector<ImuSample>& imu, const Vec3& ba, const Vec3& bg) {
  Preintegration p(imu.front(), ba, bg, euroc());
  for (std::size_t i = 1; i < imu.size(); ++i) p.add(imu[i]);
  return p;
}

}  // namespace

TEST(Preintegration, ResidualOfTheTrueStatesIsSmall) {
  // Noise-free IMU from a smooth flight; the midpoint rule's error over 0.5 s at 200 Hz is
  // O(dt^2) of the jerk: well under a millimetre and a milliradian.
  const Vec3 ba(0.05, -0.03, 0.02), bg(0.004, -0.002, 0.003);
  const Motion m = motion(200, ba, bg);
  const Preintegration p = integrate(m.imu, ba, bg);
  EXPECT_NEAR(p.dt(), 0.5, 1e-9);
  const auto& i = m.truth.front();
  const auto& j = m.truth.back();
  const Vec15 r = p.residual(i.T_world_body.p(), i.T_world_body.q(), i.v_world, ba, bg, j.T_world_body.p(), j.T_world_body.q(),
                             j.v_world, ba, bg);
  EXPECT_LT(r.segment<3>(0).norm(), 1e-3) << r.transpose();
  EXPECT_LT(r.segment<3>(3).norm(), 1e-4) << r.transpose();
  EXPECT_LT(r.segment<3>(6).norm(), 2e-3) << r.transpose();
  // A finer rate converges: the error shrinks ~4x per halving of dt.
  const Motion fine = motion(1000, ba, bg);
  const Vec15 rf = integrate(fine.imu, ba, bg)
                       .residual(i.T_world_body.p(), i.T_world_body.q(), i.v_world, ba, bg, j.T_world_body.p(),
                                 j.T_world_body.q(), j.v_world, ba, bg);
  EXPECT_LT(rf.segment<3>(0).norm(), r.segment<3>(0).norm() / 5 + 1e-9);
  // predict() is the inverse view of the same numbers.
  Vec3 Pj, Vj;
  Quat Qj;
  p.predict(i.T_world_body.p(), i.T_world_body.q(), i.v_world, Pj, Qj, Vj);
  EXPECT_LT((Pj - j.T_world_body.p()).norm(), 1e-3);
}

TEST(Preintegration, BiasJacobiansMatchFiniteDifferences) {
  const Motion m = motion(200, Vec3::Zero(), Vec3::Zero());
  const Vec3 ba(0.02, 0.01, -0.03), bg(0.001, 0.002, -0.001);
  const Preintegration p = integrate(m.imu, ba, bg);
  const double h = 1e-5;
  for (int k = 0; k < 6; ++k) {
    Vec3 dba = Vec3::Zero(), dbg = Vec3::Zero();
    (k < 3 ? dba : dbg)[k % 3] = h;
    const Preintegration plus = integrate(m.imu, ba + dba, bg + dbg), minus = integrate(m.imu, ba - dba, bg - dbg);
    const Vec3 num_p = (plus.deltaP() - minus.deltaP()) / (2 * h);
    const Vec3 num_v = (plus.deltaV() - minus.deltaV()) / (2 * h);
    const Vec3 num_q = so3::log(minus.deltaQ().conjugate() * plus.deltaQ()) / (2 * h);
    const int col = k < 3 ? 9 + k : 12 + (k - 3);
    // The analytic Jacobian is the product of per-step linearisations: it differs from the
    // true derivative by second-order terms, ~1e-4 relative over 100 steps.
    const auto& J = p.jacobian();
    EXPECT_LT((J.block<3, 1>(0, col) - num_p).norm(), 2e-3 * std::max(1.0, num_p.norm())) << "column " << col;
    EXPECT_LT((J.block<3, 1>(6, col) - num_v).norm(), 2e-3 * std::max(1.0, num_v.norm())) << "column " << col;
    EXPECT_LT((J.block<3, 1>(3, col) - num_q).norm(), 2e-3 * std::max(1.0, num_q.norm())) << "column " << col;
  }
  // First-order correction against repropagation for a small bias change.
  const Vec3 dbg(0.002, -0.001, 0.0015), dba(0.03, -0.02, 0.01);
  Vec3 cp, cv;
  Quat cq;
  p.corrected(ba + dba, bg + dbg, cp, cq, cv);
  Preintegration re = p;
  re.repropagate(ba + dba, bg + dbg);
  EXPECT_LT((cp - re.deltaP()).norm(), 1e-5);
  EXPECT_LT((cv - re.deltaV()).norm(), 1e-4);
  EXPECT_LT(quat::angularDistance(cq, re.deltaQ()), 1e-6);
  EXPECT_FALSE(p.needsRepropagation(ba + dba, bg + dbg));
  EXPECT_TRUE(p.needsRepropagation(ba, bg + Vec3(0.02, 0, 0)));
}

TEST(Preintegration, CovarianceMatchesMonteCarlo) {
  // 1500 runs of the same 0.5 s motion with independent sensor noise: the sample covariance
  // of (dp, dtheta, dv) matches the propagated one. The relative standard error of a sample
  // variance from 1500 draws is sqrt(2/1500) = 3.7%; the diagonal must agree to 15%.
  const Motion m = motion(200, Vec3::Zero(), Vec3::Zero());
  const ImuConfig cfg = euroc();
  const Preintegration clean = integrate(m.imu, Vec3::Zero(), Vec3::Zero());
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0, 1);
  const double dt = 1.0 / 200;
  const int runs = 1500;
  Eigen::Matrix<double, 9, 9> S = Eigen::Matrix<double, 9, 9>::Zero();
  for (int r = 0; r < runs; ++r) {
    std::vector<ImuSample> noisy = m.imu;
    Vec3 wa = Vec3::Zero(), wg = Vec3::Zero();  // bias random walks
    for (auto& s : noisy) {
      s.accel += cfg.accel_noise_density / std::sqrt(dt) * Vec3(n01(rng), n01(rng), n01(rng)) + wa;
      s.gyro += cfg.gyro_noise_density / std::sqrt(dt) * Vec3(n01(rng), n01(rng), n01(rng)) + wg;
      wa += cfg.accel_random_walk * std::sqrt(dt) * Vec3(n01(rng), n01(rng), n01(rng));
      wg += cfg.gyro_random_walk * std::sqrt(dt) * Vec3(n01(rng), n01(rng), n01(rng));
    }
    const Preintegration p = integrate(noisy, Vec3::Zero(), Vec3::Zero());
    Eigen::Matrix<double, 9, 1> e;
    e << p.deltaP() - clean.deltaP(), so3::log(clean.deltaQ().conjugate() * p.deltaQ()), p.deltaV() - clean.deltaV();
    S += e * e.transpose();
  }
  S /= runs;
  const Mat15& C = clean.covariance();
  for (int k = 0; k < 9; ++k) EXPECT_NEAR(S(k, k) / C(k, k), 1.0, 0.15) << "state " << k << ": " << S(k, k) << " vs " << C(k, k);
  EXPECT_GT(C(9, 9), 0.0);
}

TEST(Preintegration, RejectsSamplesOutOfOrder) {
  Preintegration p({10, Vec3::Zero(), Vec3(0, 0, 9.81)}, Vec3::Zero(), Vec3::Zero(), euroc());
  p.add({20, Vec3::Zero(), Vec3(0, 0, 9.81)});
  EXPECT_THROW(p.add({20, Vec3::Zero(), Vec3(0, 0, 9.81)}), Error);
  // At rest the residual of a resting state is zero: gravity is handled.
  const Vec15 r = p.residual(Vec3::Zero(), Quat::Identity(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(),
                             Quat::Identity(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
  EXPECT_LT(r.norm(), 1e-12);
}

TEST(Preintegration, AGapCarriesTheUnknownMotionsNoiseWhateverItsSteps) {
  // In free fall across a 0.3 s gap (zero specific force, so that the rotation's noise does not
  // reach the velocity through it): as one uncovered step (two samples) or cut by frames into six
  // of 50 ms, the covariance is the continuous white-noise model's with the unknown motion's
  // density added to the sensor's, q = sigma^2 + k^2: var(v) = q T, var(p) = q T^3 / 3, their
  // correlation sqrt(3) / 2, var(theta) = q_g T. Both are cut into the same 5 ms steps, so they
  // agree to rounding; 5 ms steps of T = 0.3 s put the discrete var(p) (dt / T)^2 / 4 = 0.007 %
  // below the continuous one, the rest is exact.
  const ImuConfig cfg = euroc();
  const Vec3 g = Vec3::Zero();
  const Timestamp T = fromSeconds(0.3);
  Preintegration one({0, Vec3::Zero(), g}, Vec3::Zero(), Vec3::Zero(), cfg);
  one.add({T, Vec3::Zero(), g}, true);
  Preintegration six({0, Vec3::Zero(), g}, Vec3::Zero(), Vec3::Zero(), cfg);
  for (int k = 1; k <= 6; ++k) six.add({T * k / 6, Vec3::Zero(), g}, true);
  EXPECT_NEAR(one.uncoveredTime(), 0.3, 1e-12);
  EXPECT_NEAR(six.uncoveredTime(), 0.3, 1e-12);
  EXPECT_LT((one.covariance() - six.covariance()).norm(), 1e-12 * one.covariance().norm());
  const double qa = cfg.accel_noise_density * cfg.accel_noise_density +
                    Preintegration::kUnknownAccelDensity * Preintegration::kUnknownAccelDensity;
  const double qg = cfg.gyro_noise_density * cfg.gyro_noise_density +
                    Preintegration::kUnknownGyroDensity * Preintegration::kUnknownGyroDensity;
  // The bias random walks add their T^3 / 3 terms (7e-8 of var(v)).
  const double var_v = qa * 0.3 + cfg.accel_random_walk * cfg.accel_random_walk * 0.027 / 3;
  const double var_theta = qg * 0.3 + cfg.gyro_random_walk * cfg.gyro_random_walk * 0.027 / 3;
  const Mat15& C = one.covariance();
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(C(6 + a, 6 + a) / var_v, 1.0, 1e-8) << a;  // the walk's discrete sum: 2e-9
    EXPECT_NEAR(C(a, a) / (qa * 0.027 / 3), 1.0, 2e-4) << a;
    EXPECT_NEAR(C(a, 6 + a) / std::sqrt(C(a, a) * C(6 + a, 6 + a)), std::sqrt(3.0) / 2, 1e-4) << a;
    EXPECT_NEAR(C(3 + a, 3 + a) / var_theta, 1.0, 1e-8) << a;
  }
  // Positive definite, so the IMU factor can whiten by its Cholesky factor; also for one
  // frame's 50 ms wholly inside a gap (as one midpoint step it was singular: its position
  // and velocity noise came from the same two samples).
  Preintegration frame({0, Vec3::Zero(), g}, Vec3::Zero(), Vec3::Zero(), cfg);
  frame.add({fromSeconds(0.05), Vec3::Zero(), g}, true);
  EXPECT_EQ(Eigen::LLT<Mat15>(C).info(), Eigen::Success);
  EXPECT_EQ(Eigen::LLT<Mat15>(frame.covariance()).info(), Eigen::Success);
  // The same samples, covered: the sensor's noise alone.
  Preintegration covered({0, Vec3::Zero(), g}, Vec3::Zero(), Vec3::Zero(), cfg);
  covered.add({T, Vec3::Zero(), g});
  EXPECT_EQ(covered.uncoveredTime(), 0.0);
  EXPECT_LT(covered.covariance()(6, 6), 1e-5 * C(6, 6));
  // Repropagated about other biases, the steps stay uncovered.
  one.repropagate(Vec3(0.1, 0, 0), Vec3::Zero());
  EXPECT_NEAR(one.covariance()(6, 6) / var_v, 1.0, 1e-8);
}

// The interval helper the estimator and the initializer share: end points interpolated at
// exactly t0 and t1, raw samples in between, gaps reported (also a buffer that ends early).
TEST(ImuInterval, InterpolatesTheEndsAndReportsGaps) {
  std::deque<ImuSample> imu;
  for (int k = 0; k <= 10; ++k)
    if (k != 6) imu.push_back({k * 10'000'000LL, Vec3(k, 0, 0), Vec3(0, 0, 2.0 * k)});  // 100 Hz, sample 6 missing
  double gap = 0;
  const auto s = imuInterval(imu, 15'000'000LL, 42'000'000LL, &gap);
  ASSERT_EQ(s.size(), 5u);  // 15 ms (interpolated), 20, 30, 40, 42 ms (interpolated)
  EXPECT_EQ(s.front().t, 15'000'000LL);
  EXPECT_NEAR(s.front().gyro.x(), 1.5, 1e-12);
  EXPECT_NEAR(s.front().accel.z(), 3.0, 1e-12);
  EXPECT_EQ(s.back().t, 42'000'000LL);
  EXPECT_NEAR(s.back().gyro.x(), 4.2, 1e-12);
  EXPECT_NEAR(gap, 0.01, 1e-12);
  imuInterval(imu, 45'000'000LL, 75'000'000LL, &gap);
  EXPECT_NEAR(gap, 0.02, 1e-12);  // 50 -> 70 ms
  const auto late = imuInterval(imu, 95'000'000LL, 130'000'000LL, &gap);
  EXPECT_EQ(late.back().t, 130'000'000LL);        // held past the buffer's end...
  EXPECT_NEAR(late.back().gyro.x(), 10.0, 1e-12);
  EXPECT_NEAR(gap, 0.03, 1e-12);                   // ...and reported: 100 -> 130 ms
  // An interval wholly past the end: the frames after an IMU that stopped. Each frame's own
  // interval (30 ms here) may be below the limit; what counts is the time since the last
  // sample (90 ms), or a run would go on estimating on extrapolated IMU forever.
  imuInterval(imu, 160'000'000LL, 190'000'000LL, &gap);
  EXPECT_NEAR(gap, 0.09, 1e-12);
}

// Which steps of an interval the raw samples do not cover: those in a gap longer than the
// tolerated one, past the last sample or before the first by more than it.
TEST(ImuInterval, UncoveredStepsAreThoseOfAGap) {
  std::deque<ImuSample> imu;
  for (int k = 0; k <= 10; ++k)
    if (k != 6) imu.push_back({k * 10'000'000LL, Vec3(k, 0, 0), Vec3::Zero()});  // 100 Hz, 50 -> 70 ms
  const auto s = imuInterval(imu, 45'000'000LL, 75'000'000LL);  // 45, 50, 70, 75 ms
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(uncoveredSteps(imu, s, 0.015), (std::vector<bool>{false, true, false}));
  EXPECT_EQ(uncoveredSteps(imu, s, 0.021), (std::vector<bool>{false, false, false}));  // 20 ms is tolerated
  // Past the end (100 ms): held, and uncovered once more than the tolerance past it.
  const auto late = imuInterval(imu, 95'000'000LL, 130'000'000LL);  // 95, 100, 130 ms
  EXPECT_EQ(uncoveredSteps(imu, late, 0.02), (std::vector<bool>{false, true}));
  EXPECT_EQ(uncoveredSteps(imu, late, 0.031), (std::vector<bool>{false, false}));
  EXPECT_EQ(uncoveredSteps(imu, imuInterval(imu, 140'000'000LL, 150'000'000LL), 0.045), (std::vector<bool>{true}));
  // Before the first sample (0 ms).
  EXPECT_EQ(uncoveredSteps(imu, imuInterval(imu, -30'000'000LL, 10'000'000LL), 0.02), (std::vector<bool>{true, false}));
  EXPECT_EQ(uncoveredSteps({}, s, 0.02), (std::vector<bool>{true, true, true}));
}

// Mean and per-sample standard deviation of both sensors (the static start and the
// zero-velocity test): gyro alternating +-0.1 about (0, 0, 0.01), accel constant.
TEST(ImuStats, MeanAndStandardDeviation) {
  std::vector<ImuSample> s;
  for (int k = 0; k < 10; ++k) s.push_back({k * 5'000'000LL, Vec3(k % 2 ? 0.1 : -0.1, 0, 0.01), Vec3(0, 0, 9.81)});
  const ImuStats st = imuStats(s);
  EXPECT_EQ(st.count, 10u);
  EXPECT_LT((st.gyro_mean - Vec3(0, 0, 0.01)).norm(), 1e-15);
  EXPECT_NEAR(st.gyro_std, 0.1, 1e-15);
  EXPECT_NEAR(st.accel_std, 0.0, 1e-12);
  EXPECT_EQ(imuStats({}).count, 0u);
}
