#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "mcvio/sim/imu_synth.hpp"
#include "mcvio/sim/renderer.hpp"
#include "mcvio/sim/scenario.hpp"
#include "mcvio/sim/trajectory.hpp"
#include "test_support.hpp"

using namespace mcvio;
using namespace mcvio::sim;
namespace fs = std::filesystem;

namespace {

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A small, fast variant of a built-in scenario (low resolution, short).
Scenario tinyScenario(double duration = 0.5) {
  Scenario sc = loadScenario("euroc-like");
  sc.duration_s = duration;
  sc.scene.texture_size = 256;
  sc.map_density = 2;
  for (auto& c : sc.cameras) {
    c.width = 188;
    c.height = 120;
    c.intrinsics = {114.7, 114.3, 91.8, 62.1};
  }
  return sc;
}

TrajectorySpec spec(const std::string& type) {
  TrajectorySpec t;
  t.type = type;
  t.size = Vec3(2.5, 1.6, 0.3);
  t.speed = 1.2;
  return t;
}

}  // namespace

TEST(Spline, DerivativesAreConsistent) {
  for (const char* type : {"figure-eight", "handheld", "ground-robot"}) {
    const PoseSpline s = makeTrajectory(spec(type), 0, 10.0);
    // Acceleration is continuous but the jerk of a cubic spline jumps at knots, so central
    // differences of v are off by up to |jump| h / 4: with h = 1 us that is < 1e-5 here.
    const double h = 1e-6;
    for (double ts = 0.5; ts < 9.5; ts += 0.37) {
      const Timestamp t = fromSeconds(ts), dt = fromSeconds(h);
      const SplineState a = s.evaluate(t - dt), b = s.evaluate(t + dt), c = s.evaluate(t);
      // Central differences: truncation O(h^2 * third derivative) ~ 1e-8 here.
      EXPECT_LT(((b.T_world_body.p() - a.T_world_body.p()) / (2 * h) - c.v_world).norm(), 1e-5) << type << " " << ts;
      EXPECT_LT(((b.v_world - a.v_world) / (2 * h) - c.a_world).norm(), 1e-4) << type << " " << ts;
      const Vec3 w = so3::log(a.T_world_body.q().conjugate() * b.T_world_body.q()) / (2 * h);
      EXPECT_LT((w - c.omega_body).norm(), 1e-4) << type << " " << ts;
    }
  }
}

// The loop of the ground robot and the walker: constant speed along a closed path, over more
// than a lap (the last half of the bottom edge was once missing: the robot stood still for
// ex / 2 / speed and then jumped back to the start).
TEST(Trajectory, LoopPathsKeepTheirSpeedOverMoreThanALap) {
  for (const char* type : {"ground-robot", "handheld"}) {
    TrajectorySpec t = spec(type);
    t.corner_radius = 0.5;
    // Perimeter 4 (hx - r) + 4 (hy - r) + 2 pi r = 15.54 m: 13 s at 1.2 m/s.
    const PoseSpline s = makeTrajectory(t, 0, 30.0);
    for (double ts = 0.5; ts < 29.5; ts += 0.05) {
      const Vec3 v = s.evaluate(fromSeconds(ts)).v_world;
      // The walker's head bobs (2.5 cm at 2 Hz: 0.31 m/s) and sways with size.z (0.3 m at
      // 0.3 rad/s: 0.09 m/s) on top of the path speed; the robot drives at exactly 1.2 m/s
      // (a spline through the analytic poses: within a few mm/s but in the corners).
      const double horizontal = Vec2(v.x(), v.y()).norm();
      EXPECT_NEAR(horizontal, 1.2, std::string(type) == "ground-robot" ? 0.03 : 0.05) << type << " at " << ts << " s";
    }
  }
}

TEST(Spline, FitReproducesASmoothTrajectory) {
  const PoseSpline truth = makeTrajectory(spec("figure-eight"), 0, 12.0);
  std::vector<std::pair<Timestamp, Pose>> samples;
  for (double t = 0.0; t <= 11.0; t += 0.005) samples.emplace_back(fromSeconds(t), truth.pose(fromSeconds(t)));
  const PoseSpline fit = PoseSpline::fit(samples, fromSeconds(0.05));
  for (double t = 1.0; t < 10.0; t += 0.1) {
    EXPECT_LT((fit.pose(fromSeconds(t)).p() - truth.pose(fromSeconds(t)).p()).norm(), 2e-3);
    EXPECT_LT(quat::angularDistance(fit.pose(fromSeconds(t)).q(), truth.pose(fromSeconds(t)).q()), 5e-3);
  }
}

TEST(ImuSynth, NoiseFreeImuIntegratesBackToTheTrajectory) {
  // RK4 on the IMU kinematics with the samples linearly interpolated between sample times:
  // the local error is O(dt^3 * jerk) per step, a few mm after 10 s; the bound is 1 cm.
  const PoseSpline traj = makeTrajectory(spec("figure-eight"), 0, 12.0);
  ImuConfig cfg;
  ImuSynthOptions o;
  o.noise = false;
  o.rate_hz = 200;
  o.initial_gyro_bias = Vec3(0.01, -0.02, 0.005);
  o.initial_accel_bias = Vec3(0.05, 0.02, -0.03);
  const auto imu = synthesizeImu(traj, fromSeconds(0.5), fromSeconds(10.5), cfg, o);
  ASSERT_EQ(imu.samples.size(), 2001u);
  const Vec3 g(0, 0, -cfg.gravity_magnitude);
  const SplineState s0 = traj.evaluate(imu.samples.front().t);
  Quat q = s0.T_world_body.q();
  Vec3 p = s0.T_world_body.p(), v = s0.v_world;
  for (std::size_t k = 0; k + 1 < imu.samples.size(); ++k) {
    const auto& a = imu.samples[k];
    const auto& b = imu.samples[k + 1];
    const double dt = toSeconds(b.t - a.t);
    auto meas = [&](double f, Vec3& w, Vec3& acc) {
      w = (1 - f) * a.gyro + f * b.gyro - o.initial_gyro_bias;
      acc = (1 - f) * a.accel + f * b.accel - o.initial_accel_bias;
    };
    // State derivative at fraction f for orientation q_, velocity v_.
    struct D { Vec3 dth, dv, dp; };
    auto deriv = [&](double f, const Quat& q_, const Vec3& v_) {
      Vec3 w, acc;
      meas(f, w, acc);
      return D{w, q_ * acc + g, v_};
    };
    const D k1 = deriv(0, q, v);
    const Quat q2 = q * so3::expQuat(0.5 * dt * k1.dth);
    const D k2 = deriv(0.5, q2, v + 0.5 * dt * k1.dv);
    const Quat q3 = q * so3::expQuat(0.5 * dt * k2.dth);
    const D k3 = deriv(0.5, q3, v + 0.5 * dt * k2.dv);
    const Quat q4 = q * so3::expQuat(dt * k3.dth);
    const D k4 = deriv(1, q4, v + dt * k3.dv);
    p += dt / 6 * (k1.dp + 2 * k2.dp + 2 * k3.dp + k4.dp);
    v += dt / 6 * (k1.dv + 2 * k2.dv + 2 * k3.dv + k4.dv);
    q = (q * so3::expQuat(dt / 6 * (k1.dth + 2 * k2.dth + 2 * k3.dth + k4.dth))).normalized();
  }
  const SplineState s1 = traj.evaluate(imu.samples.back().t);
  EXPECT_LT((p - s1.T_world_body.p()).norm(), 0.01);
  EXPECT_LT(quat::angularDistance(q, s1.T_world_body.q()), 1e-3);
  // The truth rows carry the biases used.
  EXPECT_EQ(imu.truth.back().bias_gyro, o.initial_gyro_bias);
}

TEST(ImuSynth, NoiseMatchesTheDiscretisedDensities) {
  // At rest, the sample standard deviation of the gyro equals sigma_c * sqrt(rate) within 3%
  // (30,000 samples per axis: the standard error of a standard deviation is 0.4%).
  const PoseSpline still(0, fromSeconds(0.1), std::vector<Pose>(200, Pose()));
  ImuConfig cfg;
  cfg.gyro_noise_density = 1.7e-4;
  cfg.accel_noise_density = 2e-3;
  cfg.gyro_random_walk = 0;
  cfg.accel_random_walk = 0;
  ImuSynthOptions o;
  o.rate_hz = 200;
  const auto imu = synthesizeImu(still, fromSeconds(0.2), fromSeconds(150.0), cfg, o);
  Vec3 m = Vec3::Zero(), s2 = Vec3::Zero();
  for (const auto& s : imu.samples) m += s.gyro;
  m /= imu.samples.size();
  for (const auto& s : imu.samples) s2 += (s.gyro - m).cwiseAbs2();
  const Vec3 sd = (s2 / (imu.samples.size() - 1)).cwiseSqrt();
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(sd[k], 1.7e-4 * std::sqrt(200.0), 0.03 * 1.7e-4 * std::sqrt(200.0));
  // At rest the accelerometer reads +g along the body z axis.
  EXPECT_NEAR(imu.samples[10].accel.z(), 9.81, 0.2);
}

TEST(Renderer, MapPointProjectsWhereTheSurfaceIs) {
  // A wall at x = 3 m carrying one dark Gaussian marker of 1.5 cm sigma; the camera looks at it
  // through EuRoC's distorted pinhole model. The marker's image centroid must coincide with
  // the projection of its 3D position to < 0.5 px.
  const int n = 512;
  const double texel = 0.004;  // 2.048 m tile
  ImageU8 tex(n, n, 200);
  const double mu = 300 * texel, mv = 180 * texel, sigma = 0.015;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const double du = (x + 0.5) * texel - mu, dv = (y + 0.5) * texel - mv;
      tex.at(x, y) = static_cast<std::uint8_t>(200 - 160 * std::exp(-(du * du + dv * dv) / (2 * sigma * sigma)));
    }
  Scene scene;
  const int t = scene.addTexture(Texture(tex, texel));
  const int m = scene.addMaterial({t, 1.0f, 0.5f});
  // Wall: origin (3, 1, 0), u along -y, v along +z (so texture u = 1 - y, v = z).
  scene.addQuad(Vec3(3, 1, 0), Vec3(0, -2.0, 0), Vec3(0, 0, 2.0), m);
  scene.build();
  const Vec3 marker(3, 1 - mu, mv);

  const auto cam = makeCameraModel(CameraModelType::PinholeRadtan, {458.654, 457.296, 367.215, 248.375},
                                   {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05}, 752, 480);
  RenderOptions ro;
  ro.noise_std = 0;
  ro.vignetting = 0;
  const CameraRenderer renderer(*cam);
  Mat3 R_world_cam;  // camera looking along +x, x right (-y), y down (-z), slightly rotated
  R_world_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  for (const Vec3& offset : {Vec3(0, 0, 0), Vec3(0, 0.5, 0.3), Vec3(0.5, -0.4, -0.2)}) {
    const Pose T_world_cam(R_world_cam * so3::exp(Vec3(0.05, -0.1, 0.02)), Vec3(0.5, 0.2, 0.6) + offset);
    ImageU8 img;
    std::vector<std::uint16_t> range;
    renderer.render(scene, {T_world_cam}, 1.0, ro, 1, img, &range);
    const auto expected = cam->project(T_world_cam.inverse() * marker);
    ASSERT_TRUE(expected);
    double sw = 0, sx = 0, sy = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const double w = std::max(0.0, 0.8 * 200 * 0.6 * 1.0 - img.at(x, y));  // darkness below the wall level
        if ((Vec2(x, y) - *expected).norm() > 40) continue;
        sw += w, sx += w * x, sy += w * y;
      }
    ASSERT_GT(sw, 0);
    const Vec2 found(sx / sw, sy / sw);
    EXPECT_LT((found - *expected).norm(), 0.5) << "found " << found.transpose() << " expected " << expected->transpose();
    // The range image holds the distance to the surface along the ray, in mm.
    const int ex = static_cast<int>(std::lround(expected->x())), ey = static_cast<int>(std::lround(expected->y()));
    const double true_range = (marker - T_world_cam.p()).norm();
    EXPECT_NEAR(range[static_cast<std::size_t>(ey) * img.width + ex] * 1e-3, true_range, 0.02);
  }
}

TEST(Simulator, SameSeedSameOutputOtherSeedOtherNoise) {
  const auto dir = test::tempDir("sim_seed");
  Scenario sc = tinyScenario();
  SimulateOptions one_thread;
  one_thread.threads = 1;
  simulate(sc, dir / "a", one_thread);
  simulate(sc, dir / "b");  // all cores: the output must not depend on threading
  sc.seed = 99;
  simulate(sc, dir / "c");
  for (const char* f : {"mav0/imu0/data.csv", "mav0/state_groundtruth_estimate0/data.csv", "map.ply", "mcvio.yaml"})
    EXPECT_EQ(readAll(dir / "a" / f), readAll(dir / "b" / f)) << f;
  const std::string first = (fs::directory_iterator(dir / "a/mav0/cam1/data"))->path().filename().string();
  EXPECT_EQ(readAll(dir / "a/mav0/cam1/data" / first), readAll(dir / "b/mav0/cam1/data" / first));
  EXPECT_NE(readAll(dir / "a/mav0/imu0/data.csv"), readAll(dir / "c/mav0/imu0/data.csv"));
  EXPECT_NE(readAll(dir / "a/mav0/cam1/data" / first), readAll(dir / "c/mav0/cam1/data" / first));
  fs::remove_all(dir);
}

TEST(Simulator, DatasetReadsBackThroughTheEurocReader) {
  const auto dir = test::tempDir("sim_readback");
  const Scenario sc = tinyScenario(1.0);
  const auto summary = simulate(sc, dir);
  EXPECT_EQ(summary.frames_per_camera, (std::vector<std::size_t>{21, 21}));
  const Config cfg = configForDataset(dir, std::nullopt);
  ASSERT_EQ(cfg.cameras.size(), 2u);
  const EurocDataset ds = EurocDataset::open(dir, cfg);
  ASSERT_EQ(ds.frames().size(), 21u);
  for (std::size_t j = 0; j < ds.frames().size(); ++j) {
    EXPECT_EQ(ds.frames()[j].count(), 2);
    EXPECT_EQ(ds.frames()[j].t, 1'600'000'000LL * kNanosPerSecond + static_cast<Timestamp>(j) * 50'000'000LL);
  }
  EXPECT_EQ(ds.imu().size(), 201u);
  EXPECT_EQ(ds.groundTruth().size(), ds.imu().size());
  EXPECT_TRUE(ds.missingImages().empty());
  // The calibration in sensor.yaml (EuRoC importer) and mcvio.yaml agree with the scenario.
  const Config euroc = importEurocDataset(dir);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(cfg.cameras[k].intrinsics, sc.cameras[k].intrinsics);
    EXPECT_EQ(euroc.cameras[k].intrinsics, sc.cameras[k].intrinsics);
    EXPECT_LT((euroc.cameras[k].T_body_cam.matrix() - sc.cameras[k].T_body_cam.matrix()).norm(), 1e-12);
    EXPECT_EQ(euroc.cameras[k].width, 188);
  }
  EXPECT_DOUBLE_EQ(euroc.imu.gyro_noise_density, sc.imu.gyro_noise_density);
  const auto img = ds.frames()[5].images[0]->image.get();
  EXPECT_EQ(img->width, 188);
  int w = 0, h = 0;
  const auto depth = readPng16(dir / "mav0/cam0/depth" / (std::to_string(ds.frames()[5].t) + ".png"), w, h);
  EXPECT_EQ(w, 188);
  // Inside a closed room every pixel hits a surface 0.1 - 15 m away.
  for (auto d : depth) ASSERT_TRUE(d > 100 && d < 15000) << d;
  EXPECT_GT(readPly(dir / "map.ply").points.size(), 100u);
  // scenario.yaml is the scenario as simulated: read back, it gives the same settings.
  const Scenario again = loadScenario((dir / "scenario.yaml").string());
  EXPECT_EQ(again.duration_s, sc.duration_s);
  EXPECT_EQ(again.seed, sc.seed);
  EXPECT_EQ(again.cameras.size(), sc.cameras.size());
  fs::remove_all(dir);
}

TEST(Simulator, AGroundRobotsConfigCarriesItsHeightAboveTheFloor) {
  // The quad's body drives 0.4 m above the hall's floor (z = 0): its mcvio.yaml says so, for
  // the initializer's floor scale; other motions leave the height unknown (0).
  const auto dir = test::tempDir("sim_ground");
  Scenario sc = loadScenario("quad");
  sc.duration_s = 0.1;
  sc.scene.texture_size = 64;
  sc.map_density = 1;
  sc.write_depth = false;
  for (auto& c : sc.cameras) {
    c.width = 64;
    c.height = 48;
    c.intrinsics = {32, 32, 31.5, 23.5};
  }
  simulate(sc, dir / "quad");
  EXPECT_DOUBLE_EQ(configForDataset(dir / "quad", std::nullopt).initializer.ground_height_m, 0.4);
  simulate(tinyScenario(0.1), dir / "euroc");
  EXPECT_EQ(configForDataset(dir / "euroc", std::nullopt).initializer.ground_height_m, 0.0);
  fs::remove_all(dir);
}

TEST(Simulator, ASynthesizedImusConfigStatesItsAccelerometerBias) {
  // As a datasheet would: the turn-on bias's size and how far its random walk goes over the
  // sequence, for the initializer's prior; a replayed real IMU's bias is unknown (the default).
  Scenario sc = loadScenario("euroc-like");
  sc.duration_s = 60;
  const Config c = scenarioConfig(sc);
  EXPECT_NEAR(c.initializer.accel_bias_sigma,
              std::hypot(sc.imu_synth.initial_accel_bias.norm(), sc.imu.accel_random_walk * std::sqrt(60.0)), 1e-12);
  EXPECT_NEAR(c.initializer.accel_bias_sigma, 0.044, 0.001);  // (0.02, -0.01, 0.03) m/s^2 and 0.003 m/s^3/sqrt(Hz)
  EXPECT_EQ(scenarioConfig(loadScenario("euroc-v101-real-imu")).initializer.accel_bias_sigma,
            InitializerOptions{}.accel_bias_sigma);
}

TEST(Renderer, NothingOutsideTheLensImageCircle) {
  // A 190-degree lens on an equidistant fisheye, inside a textured box that surrounds it:
  // every pixel within the image circle sees a surface, every pixel outside it is black with
  // no range — as a real fisheye's image ends at its circle.
  ImageU8 tex(64, 64, 180);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) tex.at(x, y) = static_cast<std::uint8_t>(120 + 60 * ((x / 8 + y / 8) % 2));
  Scene scene;
  const int m = scene.addMaterial({scene.addTexture(Texture(tex, 0.02)), 1.0f, 0.5f});
  const double L = 3.0;  // walls of a 6 m cube around the camera
  for (int axis = 0; axis < 3; ++axis)
    for (double sign : {-1.0, 1.0}) {
      Vec3 o = Vec3::Constant(-L), u = Vec3::Zero(), v = Vec3::Zero();
      o[axis] = sign * L;
      u[(axis + 1) % 3] = 2 * L;
      v[(axis + 2) % 3] = 2 * L;
      scene.addQuad(o, u, v, m);
    }
  scene.build();
  const auto lens = limitFieldOfView(makeCameraModel(CameraModelType::KannalaBrandt, {120, 120, 200, 150}, {0, 0, 0, 0}, 400, 300), 190);
  RenderOptions ro;
  ro.noise_std = 0;
  const CameraRenderer renderer(*lens);
  ImageU8 img;
  std::vector<std::uint16_t> range;
  renderer.render(scene, {Pose(so3::exp(Vec3(0.1, 0.2, 0.05)), Vec3(0.2, -0.1, 0.3))}, 1.0, ro, 1, img, &range);
  const double r = 120 * 95 * M_PI / 180.0;  // 199 px: cut by the top and bottom edges
  std::size_t inside = 0, outside = 0;
  for (int y = 0; y < 300; ++y)
    for (int x = 0; x < 400; ++x) {
      const double d = std::hypot(x - 200.0, y - 150.0);
      const std::size_t i = static_cast<std::size_t>(y) * 400 + x;
      if (d < r - 0.5) {
        ++inside;
        ASSERT_GT(img.pixels[i], 0) << x << "," << y;
        ASSERT_GT(range[i], 0) << x << "," << y;
      } else if (d > r + 0.5) {
        ++outside;
        ASSERT_EQ(img.pixels[i], 0) << x << "," << y;
        ASSERT_EQ(range[i], 0) << x << "," << y;
      }
    }
  EXPECT_GT(outside, 12000u);  // the sides and corners: the clipped circle covers 107,000 of 120,000 pixels
  EXPECT_GT(inside, 105000u);
  // The built-in helmet rig has such lenses.
  for (const auto& c : loadScenario("helmet-fisheye").cameras) EXPECT_DOUBLE_EQ(c.fov_deg, 190.0);
}

TEST(Simulator, EveryBuiltinScenarioParses) {
  const auto names = builtinScenarioNames();
  for (const char* n : {"euroc-like", "helmet-fisheye", "corridor", "quad", "mono", "euroc-v101-real-imu"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  for (const auto& n : names) {
    const Scenario sc = loadScenario(n);
    EXPECT_EQ(sc.name, n);
    EXPECT_FALSE(sc.cameras.empty());
    EXPECT_FALSE(sc.description.empty());
  }
  EXPECT_EQ(loadScenario("quad").cameras.size(), 4u);
  EXPECT_EQ(loadScenario("helmet-fisheye").cameras[0].width, 816);
}

TEST(Simulator, ScenesContainTheirTrajectories) {
  // Every built-in synthetic trajectory stays inside its scene: all rays from the trajectory
  // hit a surface (nothing escapes a closed scene) and no surface is closer than 0.2 m.
  for (const char* name : {"euroc-like", "helmet-fisheye", "corridor", "quad"}) {
    Scenario sc = loadScenario(name);
    sc.scene.texture_size = 64;
    const PoseSpline traj = makeTrajectory(sc.trajectory, 0, sc.duration_s);
    const Scene scene = buildScene(sc.scene, &traj);
    for (double t = 0; t < sc.duration_s; t += 0.5) {
      const Pose T = traj.pose(fromSeconds(t));
      for (const Vec3& d : {Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(0, 1, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(0, 0, -1)}) {
        const auto hit = scene.intersect(T.p(), d);
        ASSERT_TRUE(hit) << name << " t=" << t << " dir " << d.transpose();
        EXPECT_GT(hit->t, 0.2) << name << " t=" << t << " dir " << d.transpose();
      }
      // Straight down: nothing beneath the floor the scene reports, and under the ground
      // robot the floor itself (a walker may pass beside a box that is under the head).
      const auto floor = scene.intersect(T.p(), Vec3(0, 0, -1));
      ASSERT_TRUE(floor);
      if (sc.trajectory.type == "ground-robot")
        EXPECT_NEAR(T.p().z() - floor->t, scene.floorZ(), 1e-9) << name << " t=" << t;
      else
        EXPECT_GE(T.p().z() - floor->t, scene.floorZ() - 1e-9) << name << " t=" << t;
    }
  }
}

TEST(Simulator, RealImuScenarioUsesTheRealSamples) {
  MCVIO_REQUIRE_SHARED(imu_csv, "euroc/V1_01_micro/mav0/imu0/data.csv");
  Scenario sc = loadScenario("euroc-v101-real-imu");
  sc.duration_s = 0.3;
  sc.scene.texture_size = 128;
  sc.map_density = 1;
  const auto dir = test::tempDir("sim_real");
  simulate(sc, dir);
  const auto written = readEurocImu(dir / "mav0/imu0/data.csv");
  const auto real = readEurocImu(imu_csv);
  ASSERT_GE(written.size(), 60u);
  EXPECT_EQ(written[0].t, real[0].t);
  EXPECT_EQ(written[10].gyro, real[10].gyro);
  EXPECT_EQ(written[10].accel, real[10].accel);
  // Ground truth follows the real one (the drone is on the ground here: within 5 mm).
  const auto gt = readEurocGroundTruth(dir / "mav0/state_groundtruth_estimate0/data.csv");
  MCVIO_REQUIRE_SHARED(gt_csv, "euroc/V1_01_micro/mav0/state_groundtruth_estimate0/data.csv");
  const auto real_gt = readEurocGroundTruth(gt_csv);
  EXPECT_LT((gt[0].T_world_body.p() - real_gt[0].T_world_body.p()).norm(), 0.005);
  EXPECT_NEAR(gt[0].bias_gyro.z(), real_gt[0].bias_gyro.z(), 1e-6);
  fs::remove_all(dir);
}

TEST(Simulator, TexturesFromImageFiles) {
  // A picture with one dark square becomes a texture: it is cropped to a square, resampled,
  // and the dark square survives where it was (top-left quarter).
  const auto dir = test::tempDir("sim_texfile");
  ImageU8 pic(300, 200, 220);
  for (int y = 20; y < 80; ++y)
    for (int x = 70; x < 130; ++x) pic.at(x, y) = 20;  // in the centred 200x200 crop: x 20..80
  writePng(dir / "poster.png", pic);
  const Texture t = Texture::fromImage(pic, 64, 0.01);
  EXPECT_EQ(t.size(), 64);
  EXPECT_LT(t.level(0).at(16, 16), 40);   // inside the square (crop x 50/200*64 = 16)
  EXPECT_GT(t.level(0).at(48, 48), 200);  // outside
  std::string text = *builtinScenarioText("mono");
  text.replace(text.find("  boxes: 8"), 10, "  boxes: 8\n  texture_files: [poster.png]");
  const Scenario sc = parseScenario(text, (dir / "s.yaml").string(), dir);
  EXPECT_EQ(sc.scene.texture_images.size(), 1u);
  std::string bad = *builtinScenarioText("mono");
  bad.replace(bad.find("  boxes: 8"), 10, "  boxes: 8\n  texture_files: [missing.png]");
  try {
    parseScenario(bad, "s.yaml", dir);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("texture_files"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

namespace {

// The error parsing a scenario gives ("" when it parses), and a scenario's text with its first
// `from` replaced by `to`.
std::string scenarioError(const std::string& text) {
  try {
    parseScenario(text, "bad.yaml", ".");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
std::string edited(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  return pos == std::string::npos ? text : text.replace(pos, from.size(), to);
}

}  // namespace

TEST(Simulator, BadScenarioFilesAreNamed) {
  const std::string good = *builtinScenarioText("mono");
  auto edit = [&](const std::string& from, const std::string& to) { return edited(good, from, to); };
  std::string msg = scenarioError(edit("type: room", "type: castle"));
  EXPECT_NE(msg.find("scene.type"), std::string::npos) << msg;
  EXPECT_NE(msg.find("castle"), std::string::npos) << msg;
  msg = scenarioError(edit("    resolution: [752, 480]\n", ""));
  EXPECT_NE(msg.find("cameras[0].resolution"), std::string::npos) << msg;
  msg = scenarioError(edit("    rate_hz: 20\n", "    rate_hz: -20\n"));
  EXPECT_NE(msg.find("cameras[0].rate_hz"), std::string::npos) << msg;
  msg = scenarioError(edit("duration_s: 60", "duration_s: 60\nspeed_of_light: 3"));
  EXPECT_NE(msg.find("speed_of_light"), std::string::npos) << msg;
  msg = scenarioError(edit("type: figure-eight", "type: teleport"));
  EXPECT_NE(msg.find("trajectory.type"), std::string::npos) << msg;
  EXPECT_THROW(loadScenario("no-such-scenario"), Error);
}

// Found by sweeping every number of the built-in scenarios through extreme values under
// fuzz/fuzz_scenario.cpp: sizes that exhausted memory, rates that never advanced the clock,
// a texel size that made NaN pixels, an IMU without noise whose dataset `mcvio run` refused.
// Each is now refused at its key; the values a rig can mean still pass.
TEST(Simulator, ScenarioNumbersOutsideWhatARigCanMeanAreRefusedAtTheirKey) {
  const std::string good = *builtinScenarioText("mono");
  auto edit = [&](const std::string& from, const std::string& to) { return edited(good, from, to); };
  const struct {
    const char *from, *to, *key;
  } cases[] = {
      {"duration_s: 60", "duration_s: 1e300", "duration_s"},
      {"  size: [8, 8, 3.5]", "  size: [8, 1e9, 3.5]", "scene.size"},
      {"  size: [8, 8, 3.5]", "  size: [8, -8, 3.5]", "scene.size"},
      {"  boxes: 8", "  boxes: 2147483647", "scene.boxes"},
      {"  boxes: 8", "  boxes: 8\n  texel_m: 1e300", "scene.texel_m"},
      {"  boxes: 8", "  boxes: 8\n  texture_size: 1048576", "scene.texture_size"},
      {"  speed: 1.2", "  speed: 1e9", "trajectory.speed"},
      {"  speed: 1.2", "  speed: 1.2\n  knot_spacing_s: 1e-9", "trajectory.knot_spacing_s"},
      {"  rate_hz: 200", "  rate_hz: 1e-300", "imu.rate_hz"},
      {"  accelerometer_noise_density: 2.0e-3", "  accelerometer_noise_density: 0", "imu.accelerometer_noise_density"},
      {"    rate_hz: 20\n", "    rate_hz: 1e9\n", "cameras[0].rate_hz"},
      {"    resolution: [752, 480]", "    resolution: [100000, 480]", "cameras[0].resolution"},
  };
  for (const auto& c : cases) {
    const std::string msg = scenarioError(edit(c.from, c.to));
    EXPECT_NE(msg.find(std::string("'") + c.key + "'"), std::string::npos) << c.to << " -> " << msg;
  }
  // The edges themselves are accepted, and a noise-free IMU is asked for as such.
  EXPECT_EQ(scenarioError(edit("duration_s: 60", "duration_s: 86400")), "");
  EXPECT_EQ(scenarioError(edit("  rate_hz: 200", "  rate_hz: 10000\n  noise: false")), "");
  // A map too large for memory is refused when the scene is built, before it is drawn.
  SceneSpec spec;
  spec.type = "yard";
  spec.size = Vec3(1000, 1000, 10);
  spec.fit_to_trajectory = false;
  spec.texture_size = 16;
  const Scene scene = buildScene(spec, nullptr);
  try {
    (void)scene.samplePoints(10000, 1);
    FAIL() << "a map of 1e10 points was drawn";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at most 2e7"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(scene.samplePoints(0.1, 1).points.empty());
}
