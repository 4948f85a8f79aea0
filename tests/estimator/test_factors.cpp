#include <gtest/gtest.h>


#include <random>

#include "imu/euroc_imu.hpp"
#include "mcvio/estimator/factors.hpp"
#include "mcvio/sim/imu_synth.hpp"
#include "mcvio/sim/trajectory.hpp"

using namespace mcvio;

namespace {

std::mt19937 rng(11);
double u() { return std::uniform_real_distribution<double>(-1, 1)(rng); }
Vec3 rv(double s) { return s * Vec3(u(), u(), u()); }

std::array<double, 7> poseBlock(const Pose& T) {
  return {T.p().x(), T.p().y(), T.p().z(), T.q().x(), T.q().y(), T.q().z(), T.q().w()};
}

// Compares a cost function's Jacobians on the manifolds (tangent space: the ambient
// Jacobian times the manifold's PlusJacobian) with central differences along each tangent
// direction, x [+] (+-h e_i), h = 1e-6. Entries are compared against 1e-5 of the block's
// largest entry: exact zeros come out as rounding on both sides, where a purely relative
// test is meaningless. (Written here rather than with ceres::GradientChecker, whose results
// hold Eigen matrices allocated inside the Ceres library: freeing them from a sanitizer
// build, where Eigen uses its own aligned allocator, is not allowed.)
void expectJacobiansMatch(const ceres::CostFunction& cost, const std::vector<const ceres::Manifold*>& manifolds,
                          const std::vector<double*>& params) {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const int nr = cost.num_residuals();
  const auto& sizes = cost.parameter_block_sizes();
  std::vector<RowMajor> ambient;
  std::vector<double*> jptr;
  for (int size : sizes) {
    ambient.emplace_back(nr, size);
    jptr.push_back(ambient.back().data());
  }
  Eigen::VectorXd r0(nr);
  ASSERT_TRUE(cost.Evaluate(params.data(), r0.data(), jptr.data()));
  const double h = 1e-6;
  for (std::size_t b = 0; b < params.size(); ++b) {
    const ceres::Manifold* m = manifolds[b];
    const int ambient_size = sizes[b], tangent = m ? m->TangentSize() : ambient_size;
    RowMajor plus_j = RowMajor::Identity(ambient_size, tangent);
    if (m) m->PlusJacobian(params[b], plus_j.data());
    const Eigen::MatrixXd analytic = ambient[b] * plus_j;
    Eigen::MatrixXd numeric(nr, tangent);
    const std::vector<double> x0(params[b], params[b] + ambient_size);
    for (int i = 0; i < tangent; ++i) {
      Eigen::VectorXd rp(nr), rm(nr), delta = Eigen::VectorXd::Zero(tangent);
      std::vector<double> xp(x0.size()), xm(x0.size());
      delta[i] = h;
      if (m) m->Plus(x0.data(), delta.data(), xp.data()); else for (int k = 0; k < ambient_size; ++k) xp[k] = x0[k] + delta[k];
      delta[i] = -h;
      if (m) m->Plus(x0.data(), delta.data(), xm.data()); else for (int k = 0; k < ambient_size; ++k) xm[k] = x0[k] + delta[k];
      std::copy(xp.begin(), xp.end(), params[b]);
      cost.Evaluate(params.data(), rp.data(), nullptr);
      std::copy(xm.begin(), xm.end(), params[b]);
      cost.Evaluate(params.data(), rm.data(), nullptr);
      std::copy(x0.begin(), x0.end(), params[b]);
      numeric.col(i) = (rp - rm) / (2 * h);
    }
    const double scale = std::max(1e-6, analytic.cwiseAbs().maxCoeff());
    EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-5 * scale) << "block " << b << "\nanalytic\n" << analytic
                                                                          << "\nnumeric\n" << numeric;
  }
}

// The factor's templated residual, for automatic differentiation.
struct TemplatedBearing {
  const BearingFactor* f;
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, const T* d, const T* e, T* r) const {
    return (*f)(a, b, c, d, e, r);
  }
};

ImuConfig imuConfig() { return test::eurocImu(); }

}  // namespace

TEST(ImuFactor, MatchesThePreintegrationResidualAndNumericJacobians) {
  sim::TrajectorySpec spec;
  spec.type = "handheld";
  spec.size = Vec3(3, 2, 0.1);
  const auto traj = sim::makeTrajectory(spec, 0, 3.0);
  sim::ImuSynthOptions o;
  o.noise = false;
  o.initial_accel_bias = Vec3(0.03, -0.02, 0.05);
  o.initial_gyro_bias = Vec3(0.002, 0.001, -0.003);
  const auto imu = sim::synthesizeImu(traj, fromSeconds(1.0), fromSeconds(1.1), imuConfig(), o);
  Preintegration pre(imu.samples.front(), Vec3::Zero(), Vec3::Zero(), imuConfig());
  for (std::size_t i = 1; i < imu.samples.size(); ++i) pre.add(imu.samples[i]);
  std::unique_ptr<ceres::CostFunction> cost(ImuFactor::create(pre));
  std::unique_ptr<ceres::Manifold> pm(makePoseManifold());
  for (int trial = 0; trial < 10; ++trial) {
    // Random states around the truth.
    const auto& si = imu.truth.front();
    const auto& sj = imu.truth.back();
    const Pose Ti(si.T_world_body.q() * so3::expQuat(rv(0.05)), si.T_world_body.p() + rv(0.1));
    const Pose Tj(sj.T_world_body.q() * so3::expQuat(rv(0.05)), sj.T_world_body.p() + rv(0.1));
    auto pi = poseBlock(Ti), pj = poseBlock(Tj);
    std::array<double, 9> sbi, sbj;
    const Vec3 vi = si.v_world + rv(0.1), vj = sj.v_world + rv(0.1), bai = rv(0.05), bgi = rv(0.005), baj = rv(0.05), bgj = rv(0.005);
    for (int k = 0; k < 3; ++k) sbi[k] = vi[k], sbi[3 + k] = bai[k], sbi[6 + k] = bgi[k], sbj[k] = vj[k], sbj[3 + k] = baj[k], sbj[6 + k] = bgj[k];
    std::vector<double*> params = {pi.data(), sbi.data(), pj.data(), sbj.data()};
    double r[15];
    ASSERT_TRUE(cost->Evaluate(params.data(), r, nullptr));
    // The same residual as the (independent, double) preintegration code, whitened: its
    // squared norm is the Mahalanobis distance r^T cov^-1 r, here by an LDLT solve (the factor
    // whitens by the inverse Cholesky factor; any square root of the information gives it).
    const Vec15 ref = pre.residual(Ti.p(), Ti.q(), vi, bai, bgi, Tj.p(), Tj.q(), vj, baj, bgj);
    Mat15 cov = pre.covariance();
    for (int k = 0; k < 15; ++k) cov(k, k) = std::max(cov(k, k), 1e-12);
    const double mahalanobis = ref.dot(cov.ldlt().solve(ref));
    EXPECT_NEAR(Eigen::Map<Vec15>(r).squaredNorm(), mahalanobis, 1e-6 * std::max(1.0, mahalanobis));
    expectJacobiansMatch(*cost, {pm.get(), nullptr, pm.get(), nullptr}, params);
  }
  // At the true states the whitened residual is small (noise-free data: integration error only).
  const auto& si = imu.truth.front();
  const auto& sj = imu.truth.back();
  auto pi = poseBlock(si.T_world_body), pj = poseBlock(sj.T_world_body);
  std::array<double, 9> sbi{}, sbj{};
  for (int k = 0; k < 3; ++k) {
    sbi[k] = si.v_world[k], sbj[k] = sj.v_world[k];
    sbi[3 + k] = sbj[3 + k] = o.initial_accel_bias[k];
    sbi[6 + k] = sbj[6 + k] = o.initial_gyro_bias[k];
  }
  std::vector<double*> params = {pi.data(), sbi.data(), pj.data(), sbj.data()};
  double r[15];
  cost->Evaluate(params.data(), r, nullptr);
  // In units of the noise: far below 1 sigma.
  EXPECT_LT(Eigen::Map<Vec15>(r).segment<9>(0).norm(), 0.5);
}

TEST(BearingFactor, ZeroAtTheTruthAnalyticJacobiansMatchAutodiffAndNumericOnAFisheyeRig) {
  std::unique_ptr<ceres::Manifold> pm(makePoseManifold());
  for (int trial = 0; trial < 20; ++trial) {
    const Pose Th(so3::expQuat(rv(1.0)), rv(2.0)), Tt(so3::expQuat(rv(1.0)), rv(2.0)), Tbc(so3::expQuat(rv(2.0)), rv(0.1));
    // A point anywhere around the host camera, also behind it (fisheye beyond 180 degrees).
    const Vec3 x_ch = rv(1.0).normalized() * (1.0 + 4.0 * std::abs(u()));
    const Vec3 x_w = Th * (Tbc * x_ch);
    const Vec3 x_ct = (Tt * Tbc).inverse() * x_w;
    auto ph = poseBlock(Th), pt = poseBlock(Tt), pe = poseBlock(Tbc);
    double inv_depth = 1.0 / x_ch.norm(), td = 0.0;
    // Bearing velocities tangent to the bearings, as they come from tracking.
    const Vec3 bh = x_ch.normalized(), bt = x_ct.normalized();
    BearingTiming ht{0.003 * u(), (rv(0.5) - rv(0.5).dot(bh) * bh)}, tt{0.003 * u(), (rv(0.5) - rv(0.5).dot(bt) * bt)};
    // At td = 0 with dt0 = 0 the timing terms vanish: exact truth.
    const BearingFactor exact(bh, bt, 460.0 / 1.5);
    std::vector<double*> params = {ph.data(), pt.data(), pe.data(), &inv_depth, &td};
    double r[2];
    ASSERT_TRUE(exact.Evaluate(params.data(), r, nullptr));
    EXPECT_LT(std::hypot(r[0], r[1]), 1e-9);
    // Away from the truth, with time offsets: analytic = numeric, and = autodiff.
    inv_depth *= 1.3;
    td = 0.002 * u();
    const BearingFactor timed(bh, bt, 460.0 / 1.5, ht, tt);
    expectJacobiansMatch(timed, {pm.get(), pm.get(), pm.get(), nullptr, nullptr}, params);
    ceres::AutoDiffCostFunction<TemplatedBearing, 2, 7, 7, 7, 1, 1> autodiff(new TemplatedBearing{&timed});
    expectJacobiansMatch(autodiff, {pm.get(), pm.get(), pm.get(), nullptr, nullptr}, params);
    double ra[2];
    ASSERT_TRUE(timed.Evaluate(params.data(), r, nullptr));
    ASSERT_TRUE(autodiff.Evaluate(params.data(), ra, nullptr));
    EXPECT_NEAR(r[0], ra[0], 1e-12);
    EXPECT_NEAR(r[1], ra[1], 1e-12);
    EXPECT_GT(std::hypot(r[0], r[1]), 1e-6);
  }
  // The tangent basis is orthonormal and orthogonal to the bearing, for any direction.
  for (const Vec3& b : {Vec3(0, 0, 1), Vec3(0, 0, -1), Vec3(1, 0, 0), rv(1).normalized()}) {
    const auto B = BearingFactor::tangentBasis(b);
    EXPECT_LT((B.transpose() * B - Eigen::Matrix2d::Identity()).norm(), 1e-12);
    EXPECT_LT((B.transpose() * b).norm(), 1e-12);
  }
}

TEST(StatePriorFactor, ZeroAtThePriorAndNumericJacobians) {
  std::unique_ptr<ceres::Manifold> pm(makePoseManifold());
  const Pose T(so3::expQuat(rv(1.0)), rv(2.0));
  const Vec3 v = rv(1), ba = rv(0.1), bg = rv(0.01);
  Vec15 sigmas;
  sigmas << 0.01, 0.01, 0.01, 0.001, 0.001, 0.001, 0.1, 0.1, 0.1, 0.2, 0.2, 0.2, 0.02, 0.02, 0.02;
  std::unique_ptr<ceres::CostFunction> cost(StatePriorFactor::create(T, v, ba, bg, sigmas));
  auto p = poseBlock(T);
  std::array<double, 9> sb;
  for (int k = 0; k < 3; ++k) sb[k] = v[k], sb[3 + k] = ba[k], sb[6 + k] = bg[k];
  std::vector<double*> params = {p.data(), sb.data()};
  double r[15];
  ASSERT_TRUE(cost->Evaluate(params.data(), r, nullptr));
  EXPECT_LT(Eigen::Map<Vec15>(r).norm(), 1e-12);
  // A known offset: 1 sigma in x position and 2 sigmas about the world's z (yaw).
  const Pose T2(so3::expQuat(Vec3(0, 0, 0.002)) * T.q(), T.p() + Vec3(0.01, 0, 0));
  auto p2 = poseBlock(T2);
  params[0] = p2.data();
  ASSERT_TRUE(cost->Evaluate(params.data(), r, nullptr));
  EXPECT_NEAR(r[0], 1.0, 1e-9);
  EXPECT_NEAR(r[5], 2.0, 1e-6);
  expectJacobiansMatch(*cost, {pm.get(), nullptr}, params);
}
