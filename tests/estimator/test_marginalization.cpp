#include <gtest/gtest.h>

#include <ceres/rotation.h>

#include <random>

#include "mcvio/core/geometry.hpp"
#include "mcvio/estimator/factors.hpp"
#include "mcvio/estimator/marginalization.hpp"

using namespace mcvio;

namespace {

// Linear factor  r = A x_1 + B x_2 - y  over two 2-vectors (or one when B is empty).
struct Linear : ceres::CostFunction {
  Eigen::Matrix2d A, B;
  Eigen::Vector2d y;
  bool two;
  Linear(const Eigen::Matrix2d& a, const Eigen::Matrix2d& b, const Eigen::Vector2d& yy, bool t) : A(a), B(b), y(yy), two(t) {
    set_num_residuals(2);
    mutable_parameter_block_sizes()->push_back(2);
    if (two) mutable_parameter_block_sizes()->push_back(2);
  }
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    Eigen::Vector2d res = A * Eigen::Map<const Eigen::Vector2d>(p[0]) - y;
    if (two) res += B * Eigen::Map<const Eigen::Vector2d>(p[1]);
    r[0] = res[0];
    r[1] = res[1];
    using M = Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>>;
    if (J) {
      if (J[0]) M{J[0]} = A;
      if (two && J[1]) M{J[1]} = B;
    }
    return true;
  }
};

Eigen::Matrix2d rnd(std::mt19937& g) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Matrix2d m;
  m << n(g), n(g), n(g), n(g);
  return m + 2 * Eigen::Matrix2d::Identity();
}

// Relative pose factor on SE(3): r = Log(Z^-1 T_i^-1 T_j) (rotation, translation), autodiff.
struct Between {
  Pose Z;
  template <typename T>
  bool operator()(const T* pi, const T* pj, T* r) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    using Q = Eigen::Quaternion<T>;
    const Eigen::Map<const V3> ti(pi), tj(pj);
    const Eigen::Map<const Q> qi(pi + 3), qj(pj + 3);
    const Q qij = qi.conjugate() * qj;
    const V3 tij = qi.conjugate() * (tj - ti);
    const Q qe = Z.q().conjugate().cast<T>() * qij;
    const V3 te = Z.q().conjugate().cast<T>() * (tij - Z.p().cast<T>());
    const T q[4] = {qe.w(), qe.x(), qe.y(), qe.z()};
    T aa[3];
    ceres::QuaternionToAngleAxis(q, aa);
    for (int k = 0; k < 3; ++k) r[k] = aa[k], r[3 + k] = te[k];
    return true;
  }
};

// Anchors a pose: r = Log(Z^-1 T).
struct Anchor {
  Pose Z;
  template <typename T>
  bool operator()(const T* p, T* r) const {
    const T id[7] = {T(0), T(0), T(0), T(0), T(0), T(0), T(1)};
    return Between{Z}(id, p, r);
  }
};

}  // namespace

TEST(Marginalization, PriorIsTheSchurComplementOfTheDenseSystem) {
  std::mt19937 g(3);
  std::normal_distribution<double> n(0, 1);
  double a[2] = {0, 0}, b[2] = {0, 0}, c[2] = {0, 0};
  const Eigen::Matrix2d none = Eigen::Matrix2d::Zero();
  Linear f1(rnd(g), none, {n(g), n(g)}, false), f2(rnd(g), rnd(g), {n(g), n(g)}, true), f3(rnd(g), rnd(g), {n(g), n(g)}, true),
      f4(rnd(g), none, {n(g), n(g)}, false);
  Marginalizer m;
  m.addResidual(&f1, nullptr, {a});
  m.addResidual(&f2, nullptr, {a, b});
  m.marginalize({a});
  ASSERT_EQ(m.keptBlocks().size(), 1u);
  // Dense: H over [a b] from the factors' Jacobians, then Schur onto b.
  Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
  Eigen::Vector4d gr = Eigen::Vector4d::Zero();
  Eigen::Matrix<double, 2, 4> J1 = Eigen::Matrix<double, 2, 4>::Zero(), J2;
  J1.leftCols<2>() = f1.A;
  J2 << f2.A, f2.B;
  H = J1.transpose() * J1 + J2.transpose() * J2;
  gr = J1.transpose() * (-f1.y) + J2.transpose() * (-f2.y);  // residuals at x = 0
  const Eigen::Matrix2d S = H.bottomRightCorner<2, 2>() - H.block<2, 2>(2, 0) * H.topLeftCorner<2, 2>().inverse() * H.block<2, 2>(0, 2);
  const Eigen::Vector2d s = gr.tail<2>() - H.block<2, 2>(2, 0) * H.topLeftCorner<2, 2>().inverse() * gr.head<2>();
  EXPECT_LT((m.information() - S).norm(), 1e-10 * S.norm());
  EXPECT_LT((m.gradient() - s).norm(), 1e-10 * std::max(1.0, s.norm()));

  // Optimising (b, c) with the prior equals optimising (a, b, c) with all factors: the
  // problem is linear, so exactly (to solver precision).
  auto solve = [](ceres::Problem& p) {
    ceres::Solver::Options o;
    o.max_num_iterations = 20;
    o.function_tolerance = o.gradient_tolerance = o.parameter_tolerance = 1e-16;
    ceres::Solver::Summary summary;
    ceres::Solve(o, &p, &summary);
  };
  ceres::Problem::Options no_own;
  no_own.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  double fa[2] = {0, 0}, fb[2] = {0, 0}, fc[2] = {0, 0};
  ceres::Problem full(no_own);
  full.AddResidualBlock(&f1, nullptr, fa);
  full.AddResidualBlock(&f2, nullptr, fa, fb);
  full.AddResidualBlock(&f3, nullptr, fb, fc);
  full.AddResidualBlock(&f4, nullptr, fc);
  solve(full);
  std::unique_ptr<ceres::CostFunction> prior(m.makePriorFactor());
  ceres::Problem reduced(no_own);
  reduced.AddResidualBlock(prior.get(), nullptr, b);
  reduced.AddResidualBlock(&f3, nullptr, b, c);
  reduced.AddResidualBlock(&f4, nullptr, c);
  solve(reduced);
  for (int k = 0; k < 2; ++k) {
    EXPECT_NEAR(b[k], fb[k], 1e-9);
    EXPECT_NEAR(c[k], fc[k], 1e-9);
  }
}

TEST(Marginalization, PoseChainOnTheManifoldKeepsTheFullSolution) {
  // Four poses, a chain of noisy relative measurements and an anchor on the first. Solve
  // everything; marginalise the first pose at that solution (the linearisation point is the
  // optimum); solve the remaining three from perturbed values with the prior: they return
  // to the full solution.
  std::mt19937 g(8);
  std::normal_distribution<double> n(0, 1);
  auto noise = [&](double s) -> Vec3 { return Vec3(n(g), n(g), n(g)) * s; };  // a Vec3, not an expression of a temporary
  std::vector<Pose> truth;
  for (int i = 0; i < 4; ++i) truth.emplace_back(so3::expQuat(Vec3(0.1 * i, -0.2 * i, 0.3 * i)), Vec3(i, 0.5 * i, -0.2 * i));
  std::vector<std::array<double, 7>> x(4);
  auto set = [](std::array<double, 7>& b, const Pose& T) {
    b = {T.p().x(), T.p().y(), T.p().z(), T.q().x(), T.q().y(), T.q().z(), T.q().w()};
  };
  for (int i = 0; i < 4; ++i) set(x[i], Pose(truth[i].q() * so3::expQuat(noise(0.05)), truth[i].p() + noise(0.1)));
  std::vector<std::unique_ptr<ceres::CostFunction>> factors;
  factors.emplace_back(new ceres::AutoDiffCostFunction<Anchor, 6, 7>(new Anchor{truth[0]}));
  for (int i = 0; i < 3; ++i) {
    const Pose Z = truth[i].inverse() * truth[i + 1];
    factors.emplace_back(new ceres::AutoDiffCostFunction<Between, 6, 7, 7>(
        new Between{Pose(Z.q() * so3::expQuat(noise(0.01)), Z.p() + noise(0.02))}));
  }
  // A loop factor 0 -> 2 so that the prior couples more than one pose.
  factors.emplace_back(new ceres::AutoDiffCostFunction<Between, 6, 7, 7>(new Between{truth[0].inverse() * truth[2]}));
  std::unique_ptr<ceres::Manifold> pm(makePoseManifold());
  ceres::Problem::Options opts;
  opts.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  opts.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Solver::Options so;
  so.max_num_iterations = 50;
  so.function_tolerance = so.gradient_tolerance = so.parameter_tolerance = 1e-14;
  ceres::Solver::Summary sum;
  ceres::Problem full(opts);
  full.AddResidualBlock(factors[0].get(), nullptr, x[0].data());
  for (int i = 0; i < 3; ++i) full.AddResidualBlock(factors[1 + i].get(), nullptr, x[i].data(), x[i + 1].data());
  full.AddResidualBlock(factors[4].get(), nullptr, x[0].data(), x[2].data());
  for (auto& b : x) full.SetManifold(b.data(), pm.get());
  ceres::Solve(so, &full, &sum);
  const auto solution = x;

  Marginalizer m;
  for (auto& b : x) m.setManifold(b.data(), 7, pm.get());
  m.addResidual(factors[0].get(), nullptr, {x[0].data()});
  m.addResidual(factors[1].get(), nullptr, {x[0].data(), x[1].data()});
  m.addResidual(factors[4].get(), nullptr, {x[0].data(), x[2].data()});
  m.marginalize({x[0].data()});
  EXPECT_EQ(m.keptBlocks().size(), 2u);
  std::unique_ptr<ceres::CostFunction> prior(m.makePriorFactor());
  for (int i = 1; i < 4; ++i) set(x[i], Pose(truth[i].q() * so3::expQuat(noise(0.05)), truth[i].p() + noise(0.1)));
  ceres::Problem reduced(opts);
  reduced.AddResidualBlock(prior.get(), nullptr, m.keptBlocks());
  for (int i = 1; i < 3; ++i) reduced.AddResidualBlock(factors[1 + i].get(), nullptr, x[i].data(), x[i + 1].data());
  for (int i = 1; i < 4; ++i) reduced.SetManifold(x[i].data(), pm.get());
  ceres::Solve(so, &reduced, &sum);
  for (int i = 1; i < 4; ++i)
    for (int k = 0; k < 7; ++k) EXPECT_NEAR(x[i][k], solution[i][k], 1e-6) << "pose " << i << " coefficient " << k;
}

namespace {

// r = sum_k A_k x_k - y over blocks of any sizes.
struct LinearN : ceres::CostFunction {
  std::vector<Eigen::MatrixXd> A;
  Eigen::VectorXd y;
  LinearN(std::vector<Eigen::MatrixXd> a, Eigen::VectorXd yy) : A(std::move(a)), y(std::move(yy)) {
    set_num_residuals(static_cast<int>(y.size()));
    for (const auto& m : A) mutable_parameter_block_sizes()->push_back(static_cast<int>(m.cols()));
  }
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    Eigen::VectorXd res = -y;
    for (std::size_t k = 0; k < A.size(); ++k) res += A[k] * Eigen::Map<const Eigen::VectorXd>(p[k], A[k].cols());
    Eigen::Map<Eigen::VectorXd>(r, res.size()) = res;
    if (J)
      for (std::size_t k = 0; k < A.size(); ++k)
        if (J[k])
          Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(J[k], A[k].rows(), A[k].cols()) = A[k];
    return true;
  }
};

}  // namespace

// The window's case: a frame (3-dim here) and the inverse depths of the landmarks it hosts
// (scalars, each tied to the frame and to a kept block) are removed. The scalars take the
// diagonal shortcut; the result must equal the dense Schur complement.
TEST(Marginalization, ScalarBlocksTakeTheDiagonalPathAndGiveTheDenseSchurComplement) {
  std::mt19937 g(5);
  std::normal_distribution<double> n(0, 1);
  auto rm = [&](int r, int c) {
    Eigen::MatrixXd m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = n(g);
    return m;
  };
  std::vector<double> x(3, 0.1), y1(2, 0.2), y2(2, -0.3), s(6, 0.5);
  std::vector<std::unique_ptr<LinearN>> factors;
  Marginalizer mz;
  // Dense reference: variables [x(3) s(6) y1(2) y2(2)].
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(13, 13);
  Eigen::VectorXd gvec = Eigen::VectorXd::Zero(13);
  auto add = [&](std::vector<std::pair<double*, int>> blocks, std::vector<int> offsets, int rows) {
    std::vector<Eigen::MatrixXd> A;
    for (const auto& b : blocks) A.push_back(rm(rows, b.second));
    const Eigen::VectorXd yv = rm(rows, 1);
    factors.push_back(std::make_unique<LinearN>(A, yv));
    std::vector<double*> ptrs;
    for (const auto& b : blocks) ptrs.push_back(b.first);
    mz.addResidual(factors.back().get(), nullptr, ptrs);
    // r at the current values, and J, in the dense layout.
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(rows, 13);
    Eigen::VectorXd r = -yv;
    for (std::size_t k = 0; k < blocks.size(); ++k) {
      J.middleCols(offsets[k], blocks[k].second) = A[k];
      r += A[k] * Eigen::Map<const Eigen::VectorXd>(blocks[k].first, blocks[k].second);
    }
    H += J.transpose() * J;
    gvec += J.transpose() * r;
  };
  add({{x.data(), 3}}, {0}, 3);
  add({{x.data(), 3}, {y1.data(), 2}}, {0, 9}, 3);
  for (int i = 0; i < 6; ++i) add({{x.data(), 3}, {&s[static_cast<std::size_t>(i)], 1}, {i % 2 ? y1.data() : y2.data(), 2}},
                                  {0, 3 + i, i % 2 ? 9 : 11}, 2);
  add({{y1.data(), 2}, {y2.data(), 2}}, {9, 11}, 2);
  std::set<double*> drop = {x.data()};
  for (auto& v : s) drop.insert(&v);
  mz.marginalize(drop);
  const Eigen::MatrixXd Hmm = H.topLeftCorner(9, 9), Hkm = H.bottomLeftCorner(4, 9);
  const Eigen::MatrixXd ref = H.bottomRightCorner(4, 4) - Hkm * Hmm.inverse() * Hkm.transpose();
  const Eigen::VectorXd bref = gvec.tail(4) - Hkm * Hmm.inverse() * gvec.head(9);
  // The kept blocks come out in address order; map them to the dense layout.
  ASSERT_EQ(mz.keptBlocks().size(), 2u);
  const bool y1_first = mz.keptBlocks()[0] == y1.data();
  Eigen::PermutationMatrix<4> P;
  if (y1_first) P.indices() << 0, 1, 2, 3; else P.indices() << 2, 3, 0, 1;
  const Eigen::MatrixXd Hp = P.transpose() * mz.information() * P;
  const Eigen::VectorXd bp = P.transpose() * mz.gradient();
  EXPECT_LT((Hp - ref).norm(), 1e-9 * ref.norm());
  EXPECT_LT((bp - bref).norm(), 1e-9 * std::max(1.0, bref.norm()));
}

TEST(Marginalization, ThePriorIsLaidOutInTheOrderItsBlocksWereNamedNotByAddress) {
  // The layout must not follow addresses: they differ from run to run, and so would the sums.
  // Blocks in one array name their kept blocks against the address order (3, 1, 2); the prior
  // keeps that order, and its information is the one of the address order, permuted.
  std::mt19937 g(5);
  std::normal_distribution<double> n(0, 1);
  double x[4][2] = {};
  Linear f3(rnd(g), rnd(g), {n(g), n(g)}, true), f1(rnd(g), rnd(g), {n(g), n(g)}, true),
      f2(rnd(g), rnd(g), {n(g), n(g)}, true), f0(rnd(g), Eigen::Matrix2d::Zero(), {n(g), n(g)}, false);
  // Factor k couples x[k] and the dropped x[0] (B acts on x[0]).
  Marginalizer named, by_address;
  for (Marginalizer* m : {&named, &by_address}) m->addResidual(&f0, nullptr, {x[0]});
  named.addResidual(&f3, nullptr, {x[3], x[0]});
  named.addResidual(&f1, nullptr, {x[1], x[0]});
  named.addResidual(&f2, nullptr, {x[2], x[0]});
  by_address.addResidual(&f1, nullptr, {x[1], x[0]});
  by_address.addResidual(&f2, nullptr, {x[2], x[0]});
  by_address.addResidual(&f3, nullptr, {x[3], x[0]});
  named.marginalize({x[0]});
  by_address.marginalize({x[0]});
  ASSERT_EQ(named.keptBlocks(), (std::vector<double*>{x[3], x[1], x[2]}));
  ASSERT_EQ(by_address.keptBlocks(), (std::vector<double*>{x[1], x[2], x[3]}));
  // named's block i is by_address's block perm[i].
  const int perm[3] = {2, 0, 1};
  const Eigen::MatrixXd &Hn = named.information(), &Ha = by_address.information();
  ASSERT_EQ(Hn.rows(), 6);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      EXPECT_LT((Hn.block<2, 2>(2 * i, 2 * j) - Ha.block<2, 2>(2 * perm[i], 2 * perm[j])).norm(), 1e-12 * Ha.norm());
}
