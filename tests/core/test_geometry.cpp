#include <gtest/gtest.h>

#include <random>

#include "mcvio/core/geometry.hpp"

using namespace mcvio;

namespace {

std::mt19937 rng(42);

Vec3 randomVec(double scale) {
  std::normal_distribution<double> n(0.0, 1.0);
  return scale * Vec3(n(rng), n(rng), n(rng));
}

// Rotation vectors over the whole range: tiny, ordinary and close to pi.
std::vector<Vec3> testRotations() {
  std::vector<Vec3> out = {Vec3::Zero(), Vec3(1e-9, -2e-9, 3e-9), Vec3(1e-6, 0, 0)};
  for (int i = 0; i < 50; ++i) {
    Vec3 v = randomVec(1.0);
    if (v.norm() > 3.0) v *= 3.0 / v.norm();  // keep |phi| < pi, where Log is the inverse of Exp
    out.push_back(v);
  }
  for (int i = 0; i < 10; ++i) out.push_back(randomVec(1.0).normalized() * (M_PI - 1e-4));
  return out;
}

}  // namespace

TEST(So3, ExpLogRoundTrip) {
  for (const Vec3& phi : testRotations()) {
    const Vec3 back = so3::log(so3::exp(phi));
    EXPECT_LT((back - phi).norm(), 1e-9 * std::max(1.0, phi.norm())) << phi.transpose();
    EXPECT_NEAR(so3::exp(phi).determinant(), 1.0, 1e-12);
  }
}

TEST(So3, ExpMatchesEigenAngleAxis) {
  for (const Vec3& phi : testRotations()) {
    if (phi.norm() < 1e-12) continue;
    const Mat3 ref = Eigen::AngleAxisd(phi.norm(), phi.normalized()).toRotationMatrix();
    EXPECT_LT((so3::exp(phi) - ref).norm(), 1e-12);
  }
}

TEST(So3, RightJacobianMatchesNumericDifferentiation) {
  // Exp(phi + d) = Exp(phi) Exp(Jr(phi) d) + O(|d|^2): column i of Jr is the central
  // difference of Log(Exp(phi)^T Exp(phi + h e_i)) / h; error O(h^2) ~ 1e-10.
  const double h = 1e-5;
  for (const Vec3& phi : testRotations()) {
    if (phi.norm() > 3.0) continue;  // near pi the log jumps branches for +-h steps
    Mat3 num;
    for (int i = 0; i < 3; ++i) {
      const Vec3 e = Vec3::Unit(i) * h;
      const Mat3 R = so3::exp(phi);
      num.col(i) = (so3::log(R.transpose() * so3::exp(phi + e)) - so3::log(R.transpose() * so3::exp(phi - e))) / (2 * h);
    }
    EXPECT_LT((num - so3::rightJacobian(phi)).norm(), 1e-8) << phi.transpose();
    Mat3 numl;
    for (int i = 0; i < 3; ++i) {
      const Vec3 e = Vec3::Unit(i) * h;
      const Mat3 R = so3::exp(phi);
      numl.col(i) = (so3::log(so3::exp(phi + e) * R.transpose()) - so3::log(so3::exp(phi - e) * R.transpose())) / (2 * h);
    }
    EXPECT_LT((numl - so3::leftJacobian(phi)).norm(), 1e-8) << phi.transpose();
  }
}

TEST(So3, JacobianInversesAreInverses) {
  for (const Vec3& phi : testRotations()) {
    if (phi.norm() > 3.0) continue;
    EXPECT_LT((so3::rightJacobian(phi) * so3::rightJacobianInverse(phi) - Mat3::Identity()).norm(), 1e-10);
    EXPECT_LT((so3::leftJacobian(phi) * so3::leftJacobianInverse(phi) - Mat3::Identity()).norm(), 1e-10);
  }
}

TEST(So3, LogDerivativeIsRightJacobianInverse) {
  // d Log(R Exp(d)) / d d at d = 0 equals Jr^-1(Log R).
  const double h = 1e-6;
  for (int k = 0; k < 20; ++k) {
    const Vec3 phi = randomVec(0.8);
    const Mat3 R = so3::exp(phi);
    Mat3 num;
    for (int i = 0; i < 3; ++i) {
      const Vec3 e = Vec3::Unit(i) * h;
      num.col(i) = (so3::log(R * so3::exp(e)) - so3::log(R * so3::exp(-e))) / (2 * h);
    }
    EXPECT_LT((num - so3::rightJacobianInverse(phi)).norm(), 1e-8);
  }
}

TEST(So3, SkewVeeAndOrthonormalize) {
  const Vec3 a = randomVec(1), b = randomVec(1);
  EXPECT_LT((skew(a) * b - a.cross(b)).norm(), 1e-15);
  EXPECT_LT((vee(skew(a)) - a).norm(), 1e-15);
  Mat3 noisy = so3::exp(a) + 1e-4 * Mat3::Random();
  const Mat3 R = so3::orthonormalize(noisy);
  EXPECT_LT((R.transpose() * R - Mat3::Identity()).norm(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_LT((R - so3::exp(a)).norm(), 1e-3);
}

TEST(Quaternion, MultiplicationMatrices) {
  for (int k = 0; k < 10; ++k) {
    const Quat q = so3::expQuat(randomVec(1)), p = so3::expQuat(randomVec(1));
    const Quat qp = q * p;
    const Vec4 pw(p.w(), p.x(), p.y(), p.z()), qw(q.w(), q.x(), q.y(), q.z()), ref(qp.w(), qp.x(), qp.y(), qp.z());
    EXPECT_LT((quat::leftMatrix(q) * pw - ref).norm(), 1e-14);
    EXPECT_LT((quat::rightMatrix(p) * qw - ref).norm(), 1e-14);
  }
}

TEST(Quaternion, SmallAngleAndDistance) {
  const Vec3 d(1e-4, -2e-4, 3e-4);
  EXPECT_LT(quat::angularDistance(quat::smallAngle(d).normalized(), so3::expQuat(d)), 1e-11);
  const Quat q = so3::expQuat(Vec3(0, 0, 0.3));
  EXPECT_NEAR(quat::angularDistance(q, Quat::Identity()), 0.3, 1e-12);
  const Quat neg(-q.w(), -q.x(), -q.y(), -q.z());
  EXPECT_GE(quat::positiveW(neg).w(), 0.0);
  EXPECT_NEAR(quat::angularDistance(neg, q), 0.0, 1e-12);
}

TEST(Se3, ExpLogRoundTripAndGroupLaws) {
  for (int k = 0; k < 30; ++k) {
    Vec6 xi;
    xi << randomVec(2.0), randomVec(0.8);
    if (xi.tail<3>().norm() > 3.0) xi.tail<3>() *= 3.0 / xi.tail<3>().norm();
    const Pose T = Pose::exp(xi);
    EXPECT_LT((T.log() - xi).norm(), 1e-9);
    const Pose I = T * T.inverse();
    EXPECT_LT(I.p().norm(), 1e-12);
    EXPECT_LT(quat::angularDistance(I.q(), Quat::Identity()), 1e-12);
    const Pose M = Pose::fromMatrix(T.matrix());
    EXPECT_LT((M.matrix() - T.matrix()).norm(), 1e-12);
    const Vec3 x = randomVec(3.0);
    EXPECT_LT(((T.matrix() * x.homogeneous()).head<3>() - T * x).norm(), 1e-12);
  }
}

TEST(Se3, ExpMatchesMatrixExponential) {
  // exp of the 4x4 twist matrix by its Taylor series (converges fast for |xi| <= 1).
  for (int k = 0; k < 10; ++k) {
    Vec6 xi;
    xi << randomVec(0.5), randomVec(0.5);
    Mat4 X = Mat4::Zero();
    X.topLeftCorner<3, 3>() = skew(xi.tail<3>());
    X.topRightCorner<3, 1>() = xi.head<3>();
    Mat4 sum = Mat4::Identity(), term = Mat4::Identity();
    for (int n = 1; n < 30; ++n) {
      term = term * X / n;
      sum += term;
    }
    EXPECT_LT((Pose::exp(xi).matrix() - sum).norm(), 1e-12);
  }
}

TEST(Se3, Interpolation) {
  const Pose a(so3::expQuat(Vec3(0.1, 0.2, 0.3)), Vec3(1, 2, 3));
  const Pose b(a.q() * so3::expQuat(Vec3(0, 0.4, 0)), Vec3(3, 2, 1));
  EXPECT_LT((interpolate(a, b, 0).matrix() - a.matrix()).norm(), 1e-12);
  EXPECT_LT((interpolate(a, b, 1).matrix() - b.matrix()).norm(), 1e-12);
  const Pose m = interpolate(a, b, 0.5);
  EXPECT_LT((m.p() - Vec3(2, 2, 2)).norm(), 1e-12);
  EXPECT_NEAR(quat::angularDistance(a.q(), m.q()), quat::angularDistance(m.q(), b.q()), 1e-12);
  EXPECT_NEAR(quat::angularDistance(a.q(), m.q()), 0.2, 1e-9);
}
