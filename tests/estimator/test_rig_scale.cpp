// The rig's lever-arm scale (rig_scale.hpp) on a synthetic non-overlapping rig.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mcvio/estimator/initialization/rig_scale.hpp"

using namespace mcvio;

namespace {

// A body driving a quarter circle (radius 2 m, yaw 0 -> `turn`) in n frames with two
// cameras: the principal looking forward, 0.15 m ahead, and one looking left, 0.15 m to the
// left. Points on the walls of a 12 m x 12 m room. The principal camera's positions are
// handed over divided by `truth` (the SfM's unknown scale) in a frame rotated and shifted
// from the world's (the SfM's own gauge).
struct Rig {
  std::vector<Vec3> c;
  std::vector<Mat3> R_body;
  Vec3 p_bc{0.15, 0, 0};
  std::vector<RigScaleCamera> subs;
};

Mat3 yaw(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }

Rig makeRig(double truth, double turn, double noise_rad, double outlier_fraction, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> uni(-1, 1);
  const int n = 8;
  // Camera axes: z forward. Principal: along body x; subordinate: along body y.
  Mat3 R_bp, R_bs;
  R_bp << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  R_bs << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  const Pose T_bs(Quat(R_bs), Vec3(0, 0.15, 0));
  // The SfM frame: world rotated by 30 degrees about (1, 1, 0) and shifted.
  const Mat3 R_sw = Eigen::AngleAxisd(0.5, Vec3(1, 1, 0).normalized()).toRotationMatrix();
  const Vec3 t_sw(0.3, -0.2, 1.0);
  Rig rig;
  std::vector<Vec3> points;
  for (int i = 0; i < 300; ++i) {
    const int wall = i % 4;
    const double a = 6 * uni(rng), h = 1.5 * uni(rng);
    points.push_back(wall == 0 ? Vec3(6, a, h) : wall == 1 ? Vec3(-6, a, h) : wall == 2 ? Vec3(a, 6, h) : Vec3(a, -6, h));
  }
  RigScaleCamera sub{T_bs, {}, noise_rad > 0 ? noise_rad : 1e-3};
  for (int k = 0; k < n; ++k) {
    const double th = turn * k / (n - 1);
    const Mat3 R_wb = yaw(th);
    const Vec3 p_wb(2 * std::sin(th) + 0.3 * k / (n - 1), 2 * (1 - std::cos(th)), 0);
    const Vec3 p_wp = p_wb + R_wb * rig.p_bc;
    rig.c.push_back((R_sw * p_wp + t_sw) / truth);
    rig.R_body.push_back(R_sw * R_wb);
    std::unordered_map<std::uint64_t, Vec3> obs;
    const Mat3 R_ws = R_wb * R_bs;
    const Vec3 p_ws = p_wb + R_wb * T_bs.p();
    for (std::size_t j = 0; j < points.size(); ++j) {
      Vec3 x = R_ws.transpose() * (points[j] - p_ws);
      if (x.z() < 0.2 * x.norm()) continue;  // a ~150 degree field of view
      Vec3 b = x.normalized();
      if (noise_rad > 0) b = (b + noise_rad * Vec3(gauss(rng), gauss(rng), gauss(rng))).normalized();
      // Outliers: a track that jumps to another point's direction halfway.
      if (j < outlier_fraction * points.size() && k >= n / 2) b = (b + Vec3(0.05, -0.04, 0)).normalized();
      obs[j] = b;
    }
    sub.bearings.push_back(obs);
  }
  rig.subs.push_back(sub);
  return rig;
}

}  // namespace

TEST(RigScale, RecoversTheScaleExactlyWithoutNoise) {
  const Rig rig = makeRig(0.37, 0.8, 0.0, 0.0, 1);
  const auto r = rigScale(rig.c, rig.R_body, rig.p_bc, rig.subs, 0.0);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->scale, 0.37, 1e-6);
  EXPECT_GT(r->features, 100);
}

// With 1 mrad noise (0.5 px at f = 500) and a 46 degree turn, the lever arm (0.21 m between
// the cameras) moves the subordinate camera ~0.16 m off the path that λ c_k can imitate:
// ~20-40 mrad of parallax at the room's 4-8 m. Each point's own depth absorbs most of it, so
// the scale comes out to ~3 % (measured over these seeds); the test bounds it at 5 %. The
// reported sigma must be honest: the error within 3 sigma for (nearly) every seed.
TEST(RigScale, NoisyBearingsGiveAConsistentSigma) {
  int within = 0;
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    const Rig rig = makeRig(2.5, 0.8, 1e-3, 0.0, seed);
    const auto r = rigScale(rig.c, rig.R_body, rig.p_bc, rig.subs, 1.0);
    ASSERT_TRUE(r);
    EXPECT_LT(r->sigma / r->scale, 0.05);
    within += std::abs(r->scale - 2.5) < 3 * r->sigma;
  }
  EXPECT_GE(within, 19);  // 3 sigma: 99.7 % expected
}

TEST(RigScale, OutliersAreRemoved) {
  const Rig rig = makeRig(1.3, 0.8, 1e-3, 0.2, 3);
  const auto r = rigScale(rig.c, rig.R_body, rig.p_bc, rig.subs, 1.0);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->scale, 1.3, 3 * r->sigma);
  EXPECT_LT(r->sigma / r->scale, 0.05);
}

// Driving straight (no rotation) the lever arm is a constant offset: the scale must come out
// as unknown (a large sigma), not as a confident wrong number.
TEST(RigScale, WithoutRotationTheScaleIsUnobservable) {
  const Rig rig = makeRig(1.0, 1e-9, 1e-3, 0.0, 4);
  const auto r = rigScale(rig.c, rig.R_body, rig.p_bc, rig.subs, 1.0);
  if (r) {
    EXPECT_GT(r->sigma / r->scale, 0.3);
  }
}
