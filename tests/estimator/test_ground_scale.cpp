// The floor's scale (ground_scale.hpp) on synthetic SfM points: a camera 0.6 m above a floor
// in a room with walls, a low platform and stray points, seen in an SfM frame that is the
// world rotated, shifted and divided by the unknown scale.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mcvio/estimator/initialization/ground_scale.hpp"

using namespace mcvio;

namespace {

constexpr double kCameraHeight = 0.6;

struct Points {
  std::vector<Vec3> sfm;  ///< in the SfM frame (scaled by 1 / truth)
  Vec3 camera;            ///< the camera's centre there
  Vec3 down;              ///< gravity's direction there
};

struct SceneOptions {
  int floor = 120;               ///< floor points within 0.8-5 m
  int walls = 150;               ///< on walls 4 m away, 0-3 m high
  int platform = 0;              ///< on a platform's top 0.25 m above the floor
  int beneath = 0;               ///< stray points 0.2-1 m under the floor
  double depth_noise = 0.0;      ///< relative, along the ray from the camera
  double floor_tilt_deg = 0.0;   ///< the floor rises by this towards +x (a ramp)
  double down_error_deg = 0.0;   ///< the given down direction is off by this
};

Points makePoints(double truth, const SceneOptions& o, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0, 1);
  std::normal_distribution<double> gauss(0, 1);
  const Vec3 cam(0, 0, kCameraHeight);
  const double slope = std::tan(o.floor_tilt_deg * M_PI / 180);
  std::vector<Vec3> world;
  auto ground = [&](double lo, double hi) {
    const double r = lo + (hi - lo) * uni(rng), a = 2 * M_PI * uni(rng);
    return Vec2(r * std::cos(a), r * std::sin(a));
  };
  for (int i = 0; i < o.floor; ++i) {
    const Vec2 g = ground(0.8, 5.0);
    world.emplace_back(g.x(), g.y(), slope * g.x());
  }
  for (int i = 0; i < o.walls; ++i) {
    const double a = 2 * M_PI * uni(rng);
    world.emplace_back(4 * std::cos(a), 4 * std::sin(a), 3 * uni(rng));
  }
  for (int i = 0; i < o.platform; ++i) world.emplace_back(1.0 + 1.5 * uni(rng), -1.0 + 2 * uni(rng), 0.25);
  for (int i = 0; i < o.beneath; ++i) {
    const Vec2 g = ground(0.8, 4.0);
    world.emplace_back(g.x(), g.y(), -0.2 - 0.8 * uni(rng));
  }
  const Mat3 R_sw = Eigen::AngleAxisd(0.7, Vec3(0.3, -1, 0.5).normalized()).toRotationMatrix();
  const Vec3 t_sw(0.4, 1.1, -0.3);
  Points out;
  for (const Vec3& X : world) {
    const Vec3 noisy = cam + (X - cam) * (1 + o.depth_noise * gauss(rng));
    out.sfm.push_back((R_sw * noisy + t_sw) / truth);
  }
  out.camera = (R_sw * cam + t_sw) / truth;
  const Mat3 tilt = Eigen::AngleAxisd(o.down_error_deg * M_PI / 180, Vec3::UnitY()).toRotationMatrix();
  out.down = R_sw * tilt * -Vec3::UnitZ();
  return out;
}

GroundScaleOptions options() {
  GroundScaleOptions o;
  o.camera_height_m = kCameraHeight;
  return o;
}

}  // namespace

TEST(GroundScale, RecoversTheScaleWithoutNoise) {
  // Noise-free, only the walls' feet within the plane's 3 % band (about one point 4 m away,
  // at most 1.8 cm up, among ~110 floor points) move the plane: by ~1e-4 of the height.
  const Points p = makePoints(0.37, {}, 1);
  const auto g = groundScale(p.sfm, p.camera, p.down, options());
  ASSERT_TRUE(g);
  EXPECT_NEAR(g->scale / 0.37, 1.0, 2e-4);
  EXPECT_GT(g->points, 100);  // the floor points below 8 degrees of depression: nearly all
  EXPECT_EQ(g->below, 0);
  EXPECT_LT(g->tilt_deg, 0.02);
  // The uncertainty is then the model's floor (1 %).
  EXPECT_NEAR(g->sigma / g->scale, options().model_rel_sigma, 1e-5);
}

TEST(GroundScale, NoisyDepthsGiveTheScaleWithinTheirStandardError) {
  // 2 % depth noise on ~110 floor points: the plane's distance to ~0.2 %, well inside the
  // reported 1 % floor; 30 random scenes, every one within 1 %.
  SceneOptions so;
  so.depth_noise = 0.02;
  for (std::uint32_t seed = 1; seed <= 30; ++seed) {
    const Points p = makePoints(2.5, so, seed);
    const auto g = groundScale(p.sfm, p.camera, p.down, options());
    ASSERT_TRUE(g) << "seed " << seed;
    EXPECT_NEAR(g->scale / 2.5, 1.0, 0.01) << "seed " << seed;
    EXPECT_GE(g->sigma / g->scale, options().model_rel_sigma);
  }
}

TEST(GroundScale, TakesTheFloorNotAFullerLayerAboveIt) {
  // A platform 0.25 m up holds more points than the floor; the floor is the lowest layer.
  SceneOptions so;
  so.floor = 40;
  so.platform = 150;
  so.depth_noise = 0.01;
  const Points p = makePoints(1.3, so, 7);
  const auto g = groundScale(p.sfm, p.camera, p.down, options());
  ASSERT_TRUE(g);
  EXPECT_NEAR(g->scale / 1.3, 1.0, 0.02);  // the platform would give 0.6 / 0.35: 1.71
  EXPECT_LT(g->points, 60);
}

TEST(GroundScale, AGravityDirectionOffByTwoDegreesStillGivesTheScale) {
  // The plane's own normal, not the given down, measures the height: with down taken as the
  // normal the far floor points (8 degrees of depression) would move by up to 25 %.
  SceneOptions so;
  so.down_error_deg = 2.0;
  const Points p = makePoints(0.8, so, 3);
  const auto g = groundScale(p.sfm, p.camera, p.down, options());
  ASSERT_TRUE(g);
  EXPECT_NEAR(g->scale / 0.8, 1.0, 1e-3);
  EXPECT_NEAR(g->tilt_deg, 2.0, 0.05);
}

TEST(GroundScale, RefusesWhatIsNotAFloor) {
  // A ramp of 10 degrees against gravity.
  SceneOptions ramp;
  ramp.floor_tilt_deg = 10.0;
  const Points r = makePoints(1.0, ramp, 4);
  EXPECT_FALSE(groundScale(r.sfm, r.camera, r.down, options()));
  // Stray points beneath the floor, too spread to form a layer of their own but a fifth of
  // those below the camera: what was found is not the lowest surface (a pit, outliers).
  SceneOptions pit;
  pit.floor = 40;
  pit.beneath = 30;
  const Points q = makePoints(1.0, pit, 5);
  EXPECT_FALSE(groundScale(q.sfm, q.camera, q.down, options()));
  pit.beneath = 3;  // a few (under a tenth): accepted, and the floor's scale
  const Points q3 = makePoints(1.0, pit, 5);
  const auto g3 = groundScale(q3.sfm, q3.camera, q3.down, options());
  ASSERT_TRUE(g3);
  EXPECT_NEAR(g3->scale, 1.0, 2e-4);
  EXPECT_EQ(g3->below, 3);
  // No floor in view: the walls' points below the camera are too few (and too near the horizon).
  SceneOptions walls;
  walls.floor = 0;
  const Points w = makePoints(1.0, walls, 6);
  EXPECT_FALSE(groundScale(w.sfm, w.camera, w.down, options()));
  // Unknown height: no answer.
  const Points p = makePoints(1.0, {}, 8);
  EXPECT_FALSE(groundScale(p.sfm, p.camera, p.down, GroundScaleOptions{}));
}
