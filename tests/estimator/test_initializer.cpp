// The five-point solver and the multi-camera initializer.
#include <gtest/gtest.h>

#include <random>

#include "estimator/synthetic_vio.hpp"
#include "mcvio/estimator/initialization/five_point.hpp"
#include "mcvio/estimator/initialization/initializer.hpp"
#include "mcvio/imu/preintegration.hpp"
#include "test_support.hpp"

using namespace mcvio;

namespace {

std::mt19937 rng(21);
double u() { return std::uniform_real_distribution<double>(-1, 1)(rng); }

// The angle between two directions [deg].
double angleDeg(const Vec3& a, const Vec3& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// Random points around the first camera, up to `max_off_axis` from its axis (beyond 90 deg
// for fisheyes), seen from a second pose.
void randomPairs(int n, double max_off_axis, const Mat3& R, const Vec3& t, std::vector<Vec3>& b1, std::vector<Vec3>& b2) {
  b1.clear();
  b2.clear();
  while (static_cast<int>(b1.size()) < n) {
    const double th = max_off_axis * std::abs(u()), ph = M_PI * u();
    const Vec3 d(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    const Vec3 X = d * (2.0 + 6.0 * std::abs(u()));
    const Vec3 x2 = R * X + t;
    if (x2.norm() < 0.5) continue;
    b1.push_back(X.normalized());
    b2.push_back(x2.normalized());
  }
}

Mat3 essential(const Mat3& R, const Vec3& t) {
  const Mat3 E = skew(t) * R;
  return E / E.norm();  // the solver returns unit Frobenius norm
}

}  // namespace

TEST(FivePoint, TheTrueEssentialMatrixIsAmongTheSolutionsAlsoBeyond90Degrees) {
  for (int trial = 0; trial < 50; ++trial) {
    const Mat3 R = so3::exp(Vec3(u(), u(), u()) * 0.4);
    const Vec3 t = Vec3(u(), u(), u()).normalized() * 0.5;
    std::vector<Vec3> b1, b2;
    randomPairs(5, trial % 2 ? 0.5 * M_PI : 0.9 * M_PI, R, t, b1, b2);  // half the trials up to 162 deg off-axis
    const auto sols = fivePointEssential(b1.data(), b2.data());
    ASSERT_FALSE(sols.empty());
    EXPECT_LE(sols.size(), 10u);
    const Mat3 Et = essential(R, t);
    double best = 1e9;
    for (const Mat3& E : sols) {
      best = std::min({best, (E - Et).norm(), (E + Et).norm()});
      // Every solution satisfies the five constraints and the essential-matrix identities.
      for (int i = 0; i < 5; ++i) EXPECT_LT(std::abs(b2[i].dot(E * b1[i])), 1e-8);
      EXPECT_LT(std::abs(E.determinant()), 1e-8);
      EXPECT_LT((2 * E * E.transpose() * E - (E * E.transpose()).trace() * E).norm(), 1e-8);
    }
    // Both are unit Frobenius norm: the truth is recovered to rounding (up to sign).
    EXPECT_LT(best, 1e-6) << "trial " << trial;
  }
}

TEST(FivePoint, RansacRecoversThePoseWith30PercentOutliers) {
  const Mat3 R = so3::exp(Vec3(0.1, -0.25, 0.05));
  const Vec3 t = Vec3(0.4, 0.05, -0.2);
  std::vector<Vec3> b1, b2;
  randomPairs(200, 0.8 * M_PI, R, t, b1, b2);
  std::normal_distribution<double> noise(0, 0.3 / 460.0);
  for (std::size_t i = 0; i < b1.size(); ++i) {
    b1[i] = (b1[i] + Vec3(noise(rng), noise(rng), noise(rng))).normalized();
    b2[i] = (b2[i] + Vec3(noise(rng), noise(rng), noise(rng))).normalized();
    if (i % 10 < 3) b2[i] = Vec3(u(), u(), u()).normalized();  // 30 % outliers
  }
  FivePointRansacOptions o;
  o.max_iterations = 500;
  const auto r = fivePointRansac(b1, b2, o);
  ASSERT_TRUE(r);
  EXPECT_GT(r->inlier_count, 130);
  EXPECT_LT(r->inlier_count, 150);
  EXPECT_LT(so3::log(Mat3(r->pose.R.transpose() * R)).norm() * 180 / M_PI, 0.2);
  EXPECT_LT(angleDeg(r->pose.t, t), 1.0);
  int wrong = 0;
  for (std::size_t i = 0; i < b1.size(); ++i) wrong += r->inliers[i] && (i % 10 < 3);
  EXPECT_LE(wrong, 2);  // a random outlier rarely falls within 1 px of its epipolar line
}

namespace {

// Runs the initializer frame by frame on synthetic tracks; returns the result and its time.
// The frames of the first `dark_s` seconds from the start carry no features (a lens cap).
// The initializer from start_s on, for budget_s of data (after dark_s without features).
std::optional<std::pair<Initialization, double>> initialise(const test::SyntheticVio& data, std::vector<int> cams,
                                                            double start_s, double dark_s = 0, double budget_s = 4.0) {
  Initializer init(data.config, cams);
  std::deque<ImuSample> imu;
  std::size_t i = 0;
  const Timestamp t0 = data.frames.front().t + fromSeconds(start_s);
  for (const auto& f : data.frames) {
    if (f.t < t0) continue;
    while (i < data.imu.size() && data.imu[i].t <= f.t) {
      if (data.imu[i].t >= t0) imu.push_back(data.imu[i]);
      ++i;
    }
    FrontendFrame sub;
    sub.t = f.t;
    for (const auto& cf : f.cameras)
      if (std::find(cams.begin(), cams.end(), cf.camera) != cams.end()) {
        sub.cameras.push_back(cf);
        if (f.t < t0 + fromSeconds(dark_s)) sub.cameras.back().features.clear();
      }
    if (auto r = init.addFrame(f.t, sub, imu)) return std::make_pair(*r, toSeconds(f.t - t0));
    if (toSeconds(f.t - t0) > budget_s + dark_s) break;
  }
  return std::nullopt;
}

const GroundTruthState& truthAt(const test::SyntheticVio& d, Timestamp t) {
  return *std::min_element(d.truth.begin(), d.truth.end(),
                           [&](const auto& a, const auto& b) { return std::llabs(a.t - t) < std::llabs(b.t - t); });
}

// The angle between a state's gravity direction in the body frame and the truth's [deg].
double gravityErrorDeg(const test::SyntheticVio& d, const NavState& s) {
  return angleDeg(s.T_world_body.q().conjugate() * Vec3::UnitZ(),
                  truthAt(d, s.t).T_world_body.q().conjugate() * Vec3::UnitZ());
}

// The handed-over window's scale: its displacement from the oldest state to the newest
// against the truth's (1: right). The window must have a history.
double windowScale(const test::SyntheticVio& d, const Initialization& init) {
  const NavState& first = init.history.front().second;
  const double est = (init.state.T_world_body.p() - first.T_world_body.p()).norm();
  return est / (truthAt(d, init.state.t).T_world_body.p() - truthAt(d, first.t).T_world_body.p()).norm();
}

// The time the handed-over window spans [s] (0 without a history: a static start).
double windowSpan(const Initialization& init) {
  return init.history.empty() ? 0.0 : toSeconds(init.state.t - init.history.front().second.t);
}

}  // namespace

TEST(Initializer, RecoversGravityScaleVelocityAndGyroBiasFromSyntheticTracks) {
  test::SyntheticVioOptions o;
  o.duration_s = 12.0;
  o.pixel_noise = 0.5;
  auto data = test::makeSyntheticVio(o);
  for (double start : {0.0, 3.0, 6.0}) {
    const auto r = initialise(data, {0, 1}, start);
    ASSERT_TRUE(r) << "start " << start;
    const Initialization& init = r->first;
    const auto& gt = truthAt(data, init.state.t);
    if (std::getenv("INIT_DEBUG")) {
      std::vector<NavState> st;
      for (const auto& h : init.history) st.push_back(h.second);
      st.push_back(init.state);
      for (std::size_t k = 1; k < st.size(); ++k) {
        const auto& g0 = truthAt(data, st[k - 1].t);
        const auto& g1 = truthAt(data, st[k].t);
        const Vec3 de = st[k].T_world_body.p() - st[k - 1].T_world_body.p();
        const Vec3 dg = g1.T_world_body.p() - g0.T_world_body.p();
        const Vec3 re = so3::log(Mat3((st[k - 1].T_world_body.q().conjugate() * st[k].T_world_body.q()).toRotationMatrix()));
        const Vec3 rg = so3::log(Mat3((g0.T_world_body.q().conjugate() * g1.T_world_body.q()).toRotationMatrix()));
        std::printf("k %zu drot est %.4f %.4f %.4f gt %.4f %.4f %.4f dt %.3f\n", k, re.x(), re.y(), re.z(), rg.x(), rg.y(), rg.z(), toSeconds(st[k].t - st[k-1].t));
        std::printf("k %zu elev est %.2f gt %.2f deg; body-frame disp est %.3f %.3f %.3f gt %.3f %.3f %.3f\n", k, std::asin(de.normalized().z()) * 57.3, std::asin(dg.normalized().z()) * 57.3,
          (st[k-1].T_world_body.q().conjugate() * de).x(), (st[k-1].T_world_body.q().conjugate() * de).y(), (st[k-1].T_world_body.q().conjugate() * de).z(),
          (g0.T_world_body.q().conjugate() * dg).x(), (g0.T_world_body.q().conjugate() * dg).y(), (g0.T_world_body.q().conjugate() * dg).z());
        std::printf("k %zu |de| %.4f |dg| %.4f ratio %.3f  |v| %.3f gt %.3f\n", k, de.norm(), dg.norm(), de.norm() / dg.norm(),
                    st[k].v_world.norm(), g1.v_world.norm());
      }
      std::printf("bias gt %f %f %f\n", gt.bias_gyro.x(), gt.bias_gyro.y(), gt.bias_gyro.z());
    }
    // Gravity direction in the body frame.
    EXPECT_LT(gravityErrorDeg(data, init.state), 1.5) << "start " << start;
    // Scale through the window's displacement, speed directly.
    ASSERT_FALSE(init.history.empty());
    EXPECT_NEAR(windowScale(data, init), 1.0, 0.05) << "start " << start;
    EXPECT_NEAR(init.state.v_world.norm(), gt.v_world.norm(), 0.1 * gt.v_world.norm() + 0.05) << "start " << start;
    EXPECT_LT((init.state.bias_gyro - gt.bias_gyro).norm(), 0.005) << "start " << start;
    EXPECT_LT(r->second, 1.5);
    // The hand-over holds the accelerometer's bias within its prior and the tilt within what
    // that bias can tilt gravity by; yaw is the gauge.
    const double sb = data.config.initializer.accel_bias_sigma;
    ASSERT_GT(sb, 0.0);
    EXPECT_DOUBLE_EQ(init.sigmas[9], sb);
    EXPECT_DOUBLE_EQ(init.sigmas[3], sb / data.config.imu.gravity_magnitude);
    EXPECT_DOUBLE_EQ(init.sigmas[5], 1e-3);
  }
}

// A window of 10 frames 0.12 s apart from a 3 s synthetic flight's truth (euroc-like), as
// the alignment sees it: body rotations and cam0's positions in an arbitrary SfM frame (the
// world rotated and shifted, positions divided by `scale` = 2.5), and the IMU integrated
// between them about the true biases plus `accel_bias_error`.
struct ExactWindow {
  std::vector<Mat3> R;
  std::vector<Vec3> pc, v_true;
  std::vector<std::unique_ptr<Preintegration>> pre;
  std::vector<const Preintegration*> ptr;
  Vec3 g_true, p_bc;
  double scale = 2.5, g = 0;
};

ExactWindow exactWindow(const Vec3& accel_bias_error = Vec3::Zero()) {
  test::SyntheticVioOptions o;
  o.duration_s = 3.0;
  const auto data = test::makeSyntheticVio(o);
  const Pose Tbc = data.config.cameras[0].T_body_cam;
  const Pose T_sfm_w(so3::expQuat(Vec3(0.3, -0.2, 1.0)), Vec3(1, 2, 3));
  ExactWindow w;
  w.p_bc = Tbc.p();
  w.g = data.config.imu.gravity_magnitude;
  const Timestamp t0 = data.frames.front().t;
  for (int k = 0; k < 10; ++k) {
    const Timestamp t = t0 + fromSeconds(0.5 + 0.12 * k);
    const auto& s = truthAt(data, t);
    const Pose Twc = s.T_world_body * Tbc;
    w.R.push_back((T_sfm_w.q() * s.T_world_body.q()).toRotationMatrix());
    w.pc.push_back((T_sfm_w * Twc).p() / w.scale);
    w.v_true.push_back(T_sfm_w.q() * s.v_world);
    if (k == 0) {
      w.pre.push_back(nullptr);
    } else {
      const Timestamp ta = t0 + fromSeconds(0.5 + 0.12 * (k - 1));
      std::unique_ptr<Preintegration> p;
      for (const auto& x : data.imu) {
        if (x.t < ta || x.t > t) continue;
        if (!p)
          p = std::make_unique<Preintegration>(x, s.bias_accel + accel_bias_error, s.bias_gyro, data.config.imu);
        else
          p->add(x);
      }
      w.pre.push_back(std::move(p));
    }
    w.ptr.push_back(w.pre.back().get());
  }
  w.g_true = T_sfm_w.q() * Vec3(0, 0, -w.g);
  return w;
}

TEST(Initializer, LinearAlignmentRecoversScaleGravityAndVelocitiesFromExactInputs) {
  const ExactWindow w = exactWindow();
  const auto& [R, pc, v_true, pre, ptr, g_true, p_bc, scale, g] = w;
  const auto a = alignVisualInertial(R, pc, ptr, p_bc, g, 0);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->scale, scale, 0.02 * scale);
  EXPECT_LT((a->gravity - g_true).norm(), 0.1);
  const auto r = alignVisualInertial(R, pc, ptr, p_bc, g, 4, a->gravity);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->scale, scale, 0.01 * scale);
  EXPECT_LT(angleDeg(r->gravity, g_true), 0.3);
  for (std::size_t k = 0; k < v_true.size(); ++k) EXPECT_LT((r->velocities[k] - v_true[k]).norm(), 0.05) << k;

  // A scale prior (the rig's lever arms) as precise as the fit itself and 20 % off: the
  // joint estimate is their information-weighted mean (halfway: a linear fit with one more
  // row), with sigma / sqrt(2).
  ASSERT_GT(r->scale_sigma, 0.0);
  const ScalePrior prior{1.2 * r->scale, r->scale_sigma};
  const auto j = alignVisualInertial(R, pc, ptr, p_bc, g, 4, a->gravity, prior);
  ASSERT_TRUE(j);
  EXPECT_NEAR(j->scale, 0.5 * (r->scale + prior.scale), 0.1 * (prior.scale - r->scale));
  EXPECT_NEAR(j->scale_sigma, r->scale_sigma / std::sqrt(2.0), 0.1 * r->scale_sigma);
}

TEST(Initializer, LinearAlignmentEstimatesTheAccelerometerBias) {
  // The IMU integrated about an accelerometer bias 0.27 m/s^2 off (EuRoC V1_01's real bias,
  // 0.16-0.26 m/s^2, against a start at 0): taken as 0, the window's 1-2 m/s^2 of
  // acceleration carry the error into scale and gravity; estimated, under the 0.2 m/s^2 prior,
  // both come back.
  const Vec3 d(0.15, -0.20, 0.10);
  const ExactWindow w = exactWindow(d);
  const double scale = w.scale;
  const auto align = [&](double sigma) {
    const auto a = alignVisualInertial(w.R, w.pc, w.ptr, w.p_bc, w.g, 0, std::nullopt, std::nullopt, sigma);
    EXPECT_TRUE(a);
    return alignVisualInertial(w.R, w.pc, w.ptr, w.p_bc, w.g, 4, a ? a->gravity : w.g_true, std::nullopt, sigma);
  };
  const auto off = align(0.0), on = align(0.2);
  ASSERT_TRUE(off && on);
  // Measured: taken as 0, the scale 32 % off and gravity 2.9 deg; estimated, 1.0 % and 0.19
  // deg, the bias to 0.023 m/s^2. The bias-free exact window above reaches 1 % and 0.3 deg;
  // the bias's first-order Jacobians add their linearisation error.
  EXPECT_EQ(off->accel_bias, Vec3::Zero());
  EXPECT_EQ(off->accel_bias_directions, 0);
  EXPECT_GT(std::abs(off->scale / scale - 1), 0.2);
  EXPECT_GT(angleDeg(off->gravity, w.g_true), 1.5);
  EXPECT_EQ(on->accel_bias_directions, 3);  // the window turns 45 deg
  EXPECT_LE(on->accel_bias_sigma, 0.2 / std::sqrt(2.0));
  EXPECT_NEAR(on->scale, scale, 0.02 * scale);
  EXPECT_LT(angleDeg(on->gravity, w.g_true), 0.3);
  EXPECT_LT((on->accel_bias + d).norm(), 0.15 * d.norm());  // the correction: the integrations' bias minus the true one
}

TEST(Initializer, ABiasIsEstimatedOnlyAlongTheDirectionsTheWindowMeasures) {
  // A window that does not turn: a bias across gravity is then the same as a tilt of gravity,
  // and nothing in the window tells them apart; along gravity the known |g| does. The bias is
  // estimated along gravity alone; across it, it stays as integrated and the tilt takes it.
  const auto p = [](double t) {
    return Vec3(0.5 * std::sin(1.5 * t), 0.4 * std::sin(2.1 * t + 0.3), 0.2 * std::sin(1.1 * t));
  };

  const auto a = [](double t) {
    return Vec3(-1.125 * std::sin(1.5 * t), -1.764 * std::sin(2.1 * t + 0.3), -0.242 * std::sin(1.1 * t));
  };
  const double g = 9.81, dt_imu = 0.005;
  const Vec3 bias(0.15, -0.20, 0.10);
  ImuConfig noise;
  noise.accel_noise_density = 0.002;
  noise.gyro_noise_density = 0.00017;
  noise.accel_random_walk = 0.003;
  noise.gyro_random_walk = 2e-5;
  noise.gravity_magnitude = g;
  const auto sample = [&](double t) {
    ImuSample s;
    s.t = fromSeconds(t);
    s.accel = a(t) + Vec3(0, 0, g) + bias;  // specific force in the body (= world) frame
    return s;
  };
  std::vector<Mat3> R(10, Mat3::Identity());
  std::vector<Vec3> pc;
  std::vector<std::unique_ptr<Preintegration>> pre;
  std::vector<const Preintegration*> ptr;
  for (int k = 0; k < 10; ++k) {
    const double t = 0.12 * k;
    pc.push_back(p(t) / 2.0);
    if (k == 0) {
      pre.push_back(nullptr);
    } else {
      auto q = std::make_unique<Preintegration>(sample(t - 0.12), Vec3::Zero(), Vec3::Zero(), noise);
      for (int i = 1; i <= 24; ++i) q->add(sample(t - 0.12 + i * dt_imu));
      pre.push_back(std::move(q));
    }
    ptr.push_back(pre.back().get());
  }
  const auto align = [&](double sigma) {
    const auto f = alignVisualInertial(R, pc, ptr, Vec3::Zero(), g, 0, std::nullopt, std::nullopt, sigma);
    EXPECT_TRUE(f);
    return alignVisualInertial(R, pc, ptr, Vec3::Zero(), g, 4, f ? f->gravity : Vec3(0, 0, -g), std::nullopt, sigma);
  };
  const auto off = align(0.0), on = align(0.2);
  ASSERT_TRUE(off && on);
  EXPECT_EQ(on->accel_bias_directions, 1);
  // Measured: the bias correction (0.0016, -0.0021, 0.1031), the scale 2.0000, the tilt 1.445
  // deg; taken as 0, the vertical bias put the scale at 1.668 (|g| held, it has nowhere else
  // to go). Exact inputs: what is left is the bias Jacobians' linearisation.
  EXPECT_NEAR(on->accel_bias.z(), bias.z(), 0.01);
  EXPECT_LT(on->accel_bias.head<2>().norm(), 0.01);
  EXPECT_NEAR(on->scale, 2.0, 0.005 * 2.0);
  EXPECT_GT(std::abs(off->scale / 2.0 - 1), 0.1);
  EXPECT_NEAR(angleDeg(on->gravity, Vec3(0, 0, -g)), std::atan(bias.head<2>().norm() / g) * 180 / M_PI, 0.05);
}

TEST(Initializer, StartsAfterADarkSpell) {
  // The first second without features in any camera (a lens cap, a blind spell before a
  // reset), then the usual tracks: it initialises as soon after the dark as a plain start from
  // there. The dark first frame used to stay the window's oldest, with no parallax to any later
  // frame: nothing initialised in the 4 s after it.
  test::SyntheticVioOptions o;
  o.duration_s = 8.0;
  const auto data = test::makeSyntheticVio(o);
  const auto plain = initialise(data, {0, 1}, 1.0);
  const auto r = initialise(data, {0, 1}, 0.0, 1.0);
  ASSERT_TRUE(plain && r);
  // From the first frame after the dark the window is the plain start's: the same frame.
  EXPECT_NEAR(r->second - 1.0, plain->second, 0.026);
  const auto& gt = truthAt(data, r->first.state.t);
  EXPECT_NEAR(r->first.state.v_world.norm(), gt.v_world.norm(), 0.1 * gt.v_world.norm() + 0.05);
}

TEST(Initializer, InitialisesAFisheyeRigAndSaysWhyItCannotWithoutFeatures) {
  test::SyntheticVioOptions o;
  o.scenario = "helmet-fisheye";
  o.duration_s = 8.0;
  const auto data = test::makeSyntheticVio(o);
  const auto r = initialise(data, {0, 1}, 1.0);
  ASSERT_TRUE(r);
  const auto& gt = truthAt(data, r->first.state.t);
  EXPECT_LT(gravityErrorDeg(data, r->first.state), 2.0);
  EXPECT_NEAR(r->first.state.v_world.norm(), gt.v_world.norm(), 0.1 * gt.v_world.norm() + 0.05);
  EXPECT_LT(r->second, 3.0);

  // No features at all: every attempt fails and says why (no frame ties to the one before,
  // so the window keeps starting again), naming the camera.
  Initializer init(data.config, {0, 1});
  std::deque<ImuSample> imu;
  std::size_t i = 0;
  for (std::size_t k = 0; k < 40; ++k) {
    FrontendFrame f;
    f.t = data.frames[k].t;
    for (const auto& cf : data.frames[k].cameras) {
      CameraFeatures empty = cf;
      empty.features.clear();
      f.cameras.push_back(empty);
    }
    while (i < data.imu.size() && data.imu[i].t <= f.t) imu.push_back(data.imu[i++]);
    EXPECT_FALSE(init.addFrame(f.t, f, imu));
  }
  const std::string why = init.lastFailure();
  EXPECT_NE(why.find("the newest frame shares 0 features with the one before in " + data.config.cameras[0].name),
            std::string::npos)
      << why;
}

TEST(Initializer, WaitsWhileTheAlignedScaleIsUncertainAndSaysSo) {
  test::SyntheticVioOptions o;
  o.duration_s = 8.0;
  auto data = test::makeSyntheticVio(o);
  // Default threshold: it initialises, and reports an uncertainty below the threshold.
  const auto r = initialise(data, {0, 1}, 1.0);
  ASSERT_TRUE(r);
  EXPECT_GT(r->first.scale_rel_sigma, 0.0);
  EXPECT_LE(r->first.scale_rel_sigma, data.config.initializer.max_scale_uncertainty);
  // A threshold no window can meet (0.01 %; these windows measure 1.7-4.6 %): every attempt
  // declines, naming the check. Ten attempts that reached it are enough to say so (the first
  // comes 1.25 s in, once the window has its frames and parallax); each is a full SfM and
  // bundle adjustment, so the test stops there rather than trying on for seconds.
  data.config.initializer.max_scale_uncertainty = 1e-4;
  Initializer init(data.config, {0, 1});
  std::deque<ImuSample> imu;
  std::size_t i = 0, uncertain = 0;
  bool any = false;
  for (const auto& f : data.frames) {
    if (uncertain >= 10 || toSeconds(f.t - data.frames.front().t) > 5.0) break;
    while (i < data.imu.size() && data.imu[i].t <= f.t) imu.push_back(data.imu[i++]);
    any = any || init.addFrame(f.t, f, imu).has_value();
    uncertain += init.lastFailure().find("uncertain") != std::string::npos;
  }
  EXPECT_FALSE(any);
  EXPECT_EQ(uncertain, 10u) << init.lastFailure();
  EXPECT_NE(init.lastFailure().find("uncertain"), std::string::npos) << init.lastFailure();
}

TEST(Initializer, AnImuShakenBeyondItsDatasheetWaitsForTheLongerWindow) {
  // The same tracks, the IMU's white noise 10 times the configured density (a drone's rotors;
  // the V1_01 flight shows 30-70 times its datasheet's). With the datasheet's noise the window
  // spans min_window_span_s (1 s) and a little more (1.55 s); shaken, the start waits until it
  // spans min_window_span_vibrating_s (2.5 s) — the meter sees the samples' noise within their
  // first half second — and is still right. Set to 1 s, the shaken IMU starts as early as
  // before.
  test::SyntheticVioOptions o;
  o.duration_s = 8.0;
  const auto calm = test::makeSyntheticVio(o);
  o.imu_noise_scale = 10.0;
  auto shaken = test::makeSyntheticVio(o);
  const auto a = initialise(calm, {0, 1}, 1.0);
  ASSERT_TRUE(a);
  EXPECT_GE(windowSpan(a->first), calm.config.initializer.min_window_span_s);
  EXPECT_LT(windowSpan(a->first), 1.9);
  const auto b = initialise(shaken, {0, 1}, 1.0);
  ASSERT_TRUE(b);
  ASSERT_DOUBLE_EQ(shaken.config.initializer.min_window_span_vibrating_s, 2.5);
  EXPECT_GE(windowSpan(b->first), 2.5);
  EXPECT_GE(b->second, 2.5);
  EXPECT_NEAR(windowScale(shaken, b->first), 1.0, 0.05);
  EXPECT_LT(gravityErrorDeg(shaken, b->first.state), 1.5);
  shaken.config.initializer.min_window_span_vibrating_s = 1.0;
  const auto c = initialise(shaken, {0, 1}, 1.0);
  ASSERT_TRUE(c);
  EXPECT_DOUBLE_EQ(windowSpan(c->first), windowSpan(a->first));
}

TEST(Initializer, AGroundRobotDrivingStraightInitialisesFromItsHeightAboveTheFloor) {
  // The quad's robot at constant speed on a straight: no acceleration for the IMU, no turn
  // for the lever arms (only the floor's 0.6-degree vibration), so the scale is all but
  // unobservable — on these tracks the initializer without the floor took a window 1.25 s
  // in at 5.9 % uncertainty and 10 % off. Told its body's height above the floor (0.4 m;
  // the synthetic room's floor is at z = 0), it takes the scale from the floor's points.
  test::SyntheticVioOptions o;
  o.scenario = "quad";
  o.duration_s = 6.0;
  auto data = test::makeSyntheticVio(o);
  auto yaw = [](const Pose& T) { return std::atan2(T.R()(1, 0), T.R()(0, 0)); };
  // The first start whose next 4.5 s turn by less than a degree.
  double start = -1;
  for (double s = 0; s + 4.5 < o.duration_s && start < 0; s += 0.25) {
    const Timestamp t0 = data.frames.front().t + fromSeconds(s);
    const double y0 = yaw(truthAt(data, t0).T_world_body);
    bool straight = true;
    for (double d = 0; d <= 4.5 && straight; d += 0.1)
      straight = std::abs(yaw(truthAt(data, t0 + fromSeconds(d)).T_world_body) - y0) < M_PI / 180;
    if (straight) start = s;
  }
  ASSERT_GE(start, 0.0) << "no straight in the synthetic quad sequence";
  const std::vector<int> all{0, 1, 2, 3};
  ASSERT_EQ(data.config.initializer.ground_height_m, 0.0);
  data.config.initializer.ground_height_m = 0.4;
  const auto r = initialise(data, all, start);
  ASSERT_TRUE(r) << "start " << start;
  const Initialization& init = r->first;
  EXPECT_LT(gravityErrorDeg(data, init.state), 1.5);
  ASSERT_FALSE(init.history.empty());
  // The floor's scale is good to its 1 % model floor plus the SfM's noise: 3 % is the bound.
  EXPECT_NEAR(windowScale(data, init), 1.0, 0.03);
  EXPECT_NEAR(init.state.v_world.norm(), 0.8, 0.05);  // the robot's 0.8 m/s
  EXPECT_LE(init.scale_rel_sigma, data.config.initializer.max_scale_uncertainty);
  EXPECT_LT(r->second, 3.0);
}

TEST(Initializer, AWrongFloorHeightIsOutvotedWhereTheImuSeesTheScale) {
  // A window through a corner: the IMU fixes the scale. Told a height 0.15 m too high, the
  // floor says 0.70 where the IMU says 0.54 +- 0.01 (11 sigma) and is dropped, so the
  // initialisation is as good as without it (3 % off); fused, it would be 18 % off.
  test::SyntheticVioOptions o;
  o.scenario = "quad";
  o.duration_s = 14.0;
  auto data = test::makeSyntheticVio(o);
  double start = -1;  // the first start whose first 2 s turn by more than 30 degrees
  for (double s = 0; s + 4 < o.duration_s && start < 0; s += 0.25) {
    const Timestamp t0 = data.frames.front().t + fromSeconds(s);
    const Vec3 a = truthAt(data, t0).T_world_body.R().col(0);
    const Vec3 b = truthAt(data, t0 + fromSeconds(2.0)).T_world_body.R().col(0);
    if (angleDeg(a, b) > 30.0) start = s;
  }
  ASSERT_GE(start, 0.0) << "no corner in the synthetic quad sequence";
  data.config.initializer.ground_height_m = 0.55;
  const auto r = initialise(data, {0, 1, 2, 3}, start);
  ASSERT_TRUE(r) << "start " << start;
  ASSERT_FALSE(r->first.history.empty());
  EXPECT_NEAR(windowScale(data, r->first), 1.0, 0.05) << "start " << start;
}

TEST(Initializer, OnTheRealV101ImuAStartInFlightWaitsForTheLongerWindowAndIsRight) {
  // Synthetic tracks (0.5 px, correlated along a track as a tracker's) over the real IMU of
  // EuRoC V1_01, whose rotors shake it 25-60 times beyond its datasheet (the meter reads 0.05-0.12
  // m/s^2/sqrt(Hz) here, the datasheet 0.002); cam0 alone, started
  // every 3 s from 6 to 63 s of the flight. The meter sees the shaking, and every window spans
  // 2.5 s: 19 of 20 starts correct (scale within 10 %, gravity within 3 deg), the scale at most
  // 10.4 % off. With 1 s windows: 17, the worst 22.7 % off. Over seeds 1-6, 2.5 s / 2 s / 1 s
  // windows: 113 / 113 / 101 of 120 correct, the worst 9.9-15.8 % / 8.7-13.9 % / 19.0-22.7 %
  // (3 s: 101, 15.1-18.9 %; docs/benchmarks.md, where the rendered flight through the whole
  // system chose 2.5 s).
  MCVIO_REQUIRE_SHARED(gt_file, "euroc/V1_01_micro/mav0/state_groundtruth_estimate0/data.csv");
  test::SyntheticVioOptions o;
  o.scenario = "euroc-v101-real-imu";
  o.duration_s = 66.0;
  o.noise_correlation = 0.95;
  auto data = test::makeSyntheticVio(o);
  int initialised = 0, correct = 0;
  double worst_scale = 0, shortest_window = 1e9;
  for (double start = 6; start <= 63; start += 3) {
    // 5 s: the start at 9 s needs 4.3 s before its window has the parallax and the span.
    const auto r = initialise(data, {0}, start, 0, 5.0);
    if (!r || r->first.history.empty()) continue;
    ++initialised;
    const double scale = std::abs(windowScale(data, r->first) - 1);
    correct += scale <= 0.10 && gravityErrorDeg(data, r->first.state) <= 3.0;
    worst_scale = std::max(worst_scale, scale);
    shortest_window = std::min(shortest_window, windowSpan(r->first));
  }
  // The 1 s windows' worst (19.0-22.7 % over the six seeds) is beyond the bound below; they
  // are measured in docs/benchmarks.md rather than here, where under the sanitizers 20 more
  // starts would cost a minute.
  EXPECT_EQ(initialised, 20);
  EXPECT_GE(correct, 17);
  EXPECT_LT(worst_scale, 0.15);
  EXPECT_GE(shortest_window, data.config.initializer.min_window_span_vibrating_s);
}
