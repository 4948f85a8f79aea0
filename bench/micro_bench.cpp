// Micro-benchmarks (Google Benchmark) of the hot steps of the front-end and the back-end, one
// call each, on inputs generated in code so that they run anywhere:
//
//   front-end images  pyramid (752x480, 3 levels), Harris + NMS at level 1, LK of 150 points
//                     with its 3 levels, the anchored refinement of one point (21 px)
//   front-end host    RANSAC on 148 bearings (8-point without a rotation prior, 2-point with
//                     one), the candidate spacing grid (random points, and tracker-like
//                     scenes warm and cold), the tracks' thinning, the quad-tree, the
//                     corners' refinement on the base level, unprojection and projection
//                     through the pinhole-radtan (EuRoC cam0) and Kannala-Brandt (helmet) models
//   back-end          IMU preintegration of one 20 Hz frame (10 samples at 200 Hz), one
//                     bearing factor's residual and analytic Jacobians
//
// `mcvio bench frontend` / `bench backend` measure the whole system on datasets; these say
// where a change inside one step goes. Figures are per call (the benchmark's "Time"); run
// with --benchmark_repetitions=5 --benchmark_report_aggregates_only=true for medians.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "../src/frontend/tracker_common.hpp"
#include "../tests/frontend/synthetic_images.hpp"
#include "mcvio/camera/camera_model.hpp"
#include "mcvio/estimator/factors.hpp"
#include "mcvio/frontend/anchor_refine.hpp"
#include "mcvio/frontend/harris.hpp"
#include "mcvio/frontend/image_pyramid.hpp"
#include "mcvio/frontend/lk.hpp"
#include "mcvio/frontend/quadtree.hpp"
#include "mcvio/frontend/ransac.hpp"
#include "mcvio/imu/preintegration.hpp"

namespace {

using namespace mcvio;
using namespace mcvio::fe;

constexpr int kW = 752, kH = 480;
constexpr float kShiftX = 1.5f, kShiftY = -0.75f;  // the second frame's shift

// Two frames of a textured scene, the second shifted by (kShiftX, kShiftY) px.
struct Frames {
  ImageU8 a = test_images::textured(kW, kH, 7), b = test_images::textured(kW, kH, 7, kShiftX, kShiftY);
  ImagePyramid pa, pb;
  std::vector<Point2f> points;
  Frames() {
    pa.build(a, 3);
    pb.build(b, 3);
    HarrisDetector harris;
    std::vector<Corner> corners;
    HarrisOptions ho;
    ho.quality = 2e-5f;
    harris.detect(pa.level(1), nullptr, ho, corners);
    for (auto& c : corners) c.x *= 2, c.y *= 2;
    for (auto i : quadTreeSelect(corners, 150, kW, kH)) points.push_back({corners[i].x, corners[i].y});
  }
};
const Frames& frames() {
  static const Frames f;
  return f;
}

void BM_Pyramid(benchmark::State& state) {
  const Frames& f = frames();
  ImagePyramid p;
  for (auto _ : state) {
    p.build(f.a, 3);
    benchmark::DoNotOptimize(p.level(3).valuesOrigin());  // the levels above the base hold floats only
  }
}
BENCHMARK(BM_Pyramid)->Unit(benchmark::kMicrosecond);

// The same without the base level's bytes (the tracker's fast profile: no anchors).
void BM_PyramidFloatsOnly(benchmark::State& state) {
  const Frames& f = frames();
  ImagePyramid p;
  for (auto _ : state) {
    p.build(f.a, 3, false);
    benchmark::DoNotOptimize(p.level(3).valuesOrigin());
  }
}
BENCHMARK(BM_PyramidFloatsOnly)->Unit(benchmark::kMicrosecond);

void BM_HarrisLevel1(benchmark::State& state) {
  const Frames& f = frames();
  HarrisDetector harris;
  HarrisOptions ho;
  ho.quality = 2e-5f;
  std::vector<Corner> corners;
  for (auto _ : state) {
    harris.detect(f.pa.level(1), nullptr, ho, corners);
    benchmark::DoNotOptimize(corners.data());
  }
  state.counters["corners"] = static_cast<double>(corners.size());
}
BENCHMARK(BM_HarrisLevel1)->Unit(benchmark::kMicrosecond);

void BM_Lk150(benchmark::State& state) {
  const Frames& f = frames();
  LkTracker lk;
  LkOptions o;
  o.window = 15;
  std::vector<Point2f> est;
  std::vector<LkStatus> status;
  for (auto _ : state) {
    est = f.points;
    lk.track(f.pa, f.pb, f.points, est, status, o, 3);
    benchmark::DoNotOptimize(est.data());
  }
  state.counters["points"] = static_cast<double>(f.points.size());
}
BENCHMARK(BM_Lk150)->Unit(benchmark::kMicrosecond);

void BM_AnchorRefine21(benchmark::State& state) {
  const Frames& f = frames();
  AnchorOptions ao;
  ao.window = 21;
  AnchorRefiner refiner(ao);
  const GrayView va{f.a.pixels.data(), kW, kH, kW}, vb{f.b.pixels.data(), kW, kH, kW};
  std::vector<Anchor> anchors(f.points.size());
  for (std::size_t i = 0; i < f.points.size(); ++i) refiner.makeAnchor(va, f.points[i], anchors[i]);
  const std::vector<Anchor> fresh = anchors;
  // Start offset from the true position: 0 = the un-shifted point, a frame-to-frame result
  // 1.7 px off; 1 = 0.2 px off, about a frame-to-frame step's error (median 0.16 px on
  // euroc-like). Only the warp and the validity change in a refinement: they are reset
  // instead of copying the anchor, whose buffers would make each iteration allocate.
  const bool near = state.range(0) == 1;
  std::size_t i = 0;
  for (auto _ : state) {
    Anchor& a = anchors[i];
    std::copy(fresh[i].A, fresh[i].A + 4, a.A);
    a.valid = fresh[i].valid;
    Point2f q = f.points[i];
    if (near) q = {q.x + kShiftX + 0.16f, q.y + kShiftY - 0.12f};
    benchmark::DoNotOptimize(refiner.refine(vb, a, q));
    i = (i + 1) % f.points.size();
  }
}
BENCHMARK(BM_AnchorRefine21)->Arg(0)->Arg(1)->ArgName("near")->Unit(benchmark::kNanosecond);

// The detection's host steps after Harris: the quad-tree choosing 22 of 75 spaced
// candidates, and the corners found on level 1 put back on the base level's Harris maximum
// (refineCorner, radius 2), as the tracker does for each new feature.
void BM_QuadTreeSelect(benchmark::State& state) {
  const Frames& f = frames();
  std::vector<Corner> cands;
  for (std::size_t i = 0; i < f.points.size(); i += 2)
    cands.push_back({f.points[i].x, f.points[i].y, static_cast<float>(i % 7 + 1)});
  for (auto _ : state) benchmark::DoNotOptimize(quadTreeSelect(cands, 22, kW, kH));
  state.counters["candidates"] = static_cast<double>(cands.size());
}
BENCHMARK(BM_QuadTreeSelect)->Unit(benchmark::kMicrosecond);

void BM_RefineCorner22(benchmark::State& state) {
  const Frames& f = frames();
  HarrisOptions ho;
  for (auto _ : state)
    for (std::size_t i = 0; i < 22; ++i) {
      float x = f.points[i].x, y = f.points[i].y;
      refineCorner(f.a.pixels.data(), kW, kH, kW, 2, ho, x, y);
      benchmark::DoNotOptimize(x + y);
    }
}
BENCHMARK(BM_RefineCorner22)->Unit(benchmark::kMicrosecond);

// 148 bearings of points 2-10 m away seen from two poses 5 cm apart, 2 of them outliers.
struct BearingPairs {
  std::vector<Vec3> prev, curr;
  Mat3 R_prev_curr;
  BearingPairs() {
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1), d(2, 10);
    const Mat3 R_curr_prev = Eigen::AngleAxisd(0.02, Vec3(0.3, 1, 0.2).normalized()).toRotationMatrix();
    const Vec3 t(0.05, 0.01, 0.0);
    R_prev_curr = R_curr_prev.transpose();
    for (int i = 0; i < 148; ++i) {
      const Vec3 p = Vec3(u(rng), 0.7 * u(rng), 1.0).normalized() * d(rng);
      prev.push_back(p.normalized());
      Vec3 c = (R_curr_prev * p + t).normalized();
      if (i % 74 == 5) c = (c + Vec3(0.05, -0.03, 0)).normalized();
      curr.push_back(c);
    }
  }
};
const BearingPairs& bearingPairs() {
  static const BearingPairs b;
  return b;
}

void BM_Ransac8Point(benchmark::State& state) {
  const BearingPairs& b = bearingPairs();
  RansacOptions ro;
  for (auto _ : state) benchmark::DoNotOptimize(ransacBearings(b.prev, b.curr, std::nullopt, ro));
}
BENCHMARK(BM_Ransac8Point)->Unit(benchmark::kMicrosecond);

void BM_Ransac2Point(benchmark::State& state) {
  const BearingPairs& b = bearingPairs();
  RansacOptions ro;
  for (auto _ : state) benchmark::DoNotOptimize(ransacBearings(b.prev, b.curr, b.R_prev_curr, ro));
}
BENCHMARK(BM_Ransac2Point)->Unit(benchmark::kMicrosecond);

// ~900 candidate corners tested against 130 tracks 30 px apart, as detection does each frame.
void BM_DistanceGrid(benchmark::State& state) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(0, kW), uy(0, kH);
  std::vector<Vec2> tracks, candidates;
  for (int i = 0; i < 130; ++i) tracks.emplace_back(ux(rng), uy(rng));
  for (int i = 0; i < 900; ++i) candidates.emplace_back(ux(rng), uy(rng));
  frontend_detail::DistanceGrid grid(30, kW, kH);
  for (auto _ : state) {
    grid.clear();
    for (const auto& t : tracks) grid.add(t);
    int near = 0;
    for (const auto& c : candidates) near += grid.near(c) ? 1 : 0;
    benchmark::DoNotOptimize(near);
  }
}
BENCHMARK(BM_DistanceGrid)->Unit(benchmark::kMicrosecond);

// As the tracker meets them: ~130 tracks at least 30 px apart (darts thrown until they fill
// the image), and 885 Harris corners of which five in six lie within a few pixels of a track
// (a track sits on a corner, found again) and the rest anywhere; then 150 tracks of random
// lengths thinned longest first.
struct SpacedScene {
  std::vector<Vec2> tracks, corners;
  std::vector<Feature> features;
  explicit SpacedScene(unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> ux(0, kW), uy(0, kH), jitter(-3, 3), u(0, 1);
    for (int dart = 0; dart < 20000 && tracks.size() < 130; ++dart) {
      const Vec2 p(ux(rng), uy(rng));
      bool close = false;
      for (const auto& t : tracks) close |= (t - p).squaredNorm() < 900;
      if (!close) tracks.push_back(p);
    }
    std::uniform_int_distribution<std::size_t> pick(0, tracks.size() - 1);
    std::uniform_int_distribution<int> len(1, 30);
    for (int i = 0; i < 885; ++i)
      corners.push_back(u(rng) < 5.0 / 6 ? Vec2(tracks[pick(rng)] + Vec2(jitter(rng), jitter(rng)))
                                         : Vec2(ux(rng), uy(rng)));
    for (std::size_t i = 0; i < 150; ++i) {
      Feature f;
      f.id = i;
      f.pixel = i < tracks.size() ? tracks[i] : Vec2(tracks[pick(rng)] + Vec2(jitter(rng), jitter(rng)) * 5.0);
      f.track_length = len(rng);
      features.push_back(f);
    }
  }
};
// Scenes in turn, each after 4 MB of other memory read (as LK's and Harris' images are
// between two frames' decisions): cold caches, and no pattern for the branch predictor to learn.
std::vector<SpacedScene> spacedScenes() {
  std::vector<SpacedScene> s;
  for (unsigned seed = 1; seed <= 16; ++seed) s.emplace_back(seed);
  return s;
}
void evictCaches(benchmark::State& state) {
  static std::vector<float> other(1 << 20, 1.f);
  state.PauseTiming();
  float sum = 0;
  for (std::size_t i = 0; i < other.size(); i += 16) sum += other[i]++;
  benchmark::DoNotOptimize(sum);
  state.ResumeTiming();
}
void BM_DistanceGridSpaced(benchmark::State& state) {
  const auto scenes = spacedScenes();
  frontend_detail::DistanceGrid grid(30, kW, kH);
  std::size_t k = 0;
  for (auto _ : state) {
    const SpacedScene& scene = scenes[k++ % scenes.size()];
    if (state.range(0)) evictCaches(state);
    grid.clear();
    for (const auto& t : scene.tracks) grid.add(t);
    int near = 0;
    for (const auto& c : scene.corners) near += grid.near(c) ? 1 : 0;
    benchmark::DoNotOptimize(near);
  }
}
BENCHMARK(BM_DistanceGridSpaced)->Arg(0)->Arg(1)->ArgName("cold")->Unit(benchmark::kMicrosecond);
void BM_ThinByDistance150(benchmark::State& state) {
  const auto scenes = spacedScenes();
  frontend_detail::DistanceGrid grid(30, kW, kH);
  std::vector<std::uint32_t> order;
  std::vector<Feature> features, kept;
  std::size_t k = 0;
  for (auto _ : state) {
    const SpacedScene& scene = scenes[k++ % scenes.size()];
    if (state.range(0)) evictCaches(state);
    features = scene.features;
    frontend_detail::thinByDistance(features, grid, order, kept);
    benchmark::DoNotOptimize(features.data());
  }
}
BENCHMARK(BM_ThinByDistance150)->Arg(0)->Arg(1)->ArgName("cold")->Unit(benchmark::kMicrosecond);

CameraModelPtr eurocCam0() {
  return makeCameraModel(CameraModelType::PinholeRadtan, {458.654, 457.296, 367.215, 248.375},
                         {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05}, kW, kH);
}
CameraModelPtr helmetFisheye() {
  return makeCameraModel(CameraModelType::KannalaBrandt, {220.0, 220.0, 408.0, 343.0}, {0.01, -0.004, 0.0008, -0.0001}, 816, 686);
}

// 300 pixels spread over the valid image (inside 85 % of the fisheye's radius).
std::vector<Vec2> pixelsOf(const CameraModel& m) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Vec2> px;
  while (px.size() < 300) {
    const Vec2 p(u(rng) * (m.width() - 1), u(rng) * (m.height() - 1));
    if (m.type() == CameraModelType::KannalaBrandt && (p - Vec2(408, 343)).norm() > 0.85 * 343) continue;
    px.push_back(p);
  }
  return px;
}

void unprojectBench(benchmark::State& state, const CameraModel& m) {
  const auto px = pixelsOf(m);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(m.unproject(px[i]));
    i = i + 1 == px.size() ? 0 : i + 1;
  }
}
void projectBench(benchmark::State& state, const CameraModel& m) {
  std::vector<Vec3> rays;
  for (const auto& p : pixelsOf(m)) rays.push_back(*m.unproject(p));
  std::size_t i = 0;
  Mat23 J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(m.project(rays[i], &J));
    i = i + 1 == rays.size() ? 0 : i + 1;
  }
}
void BM_UnprojectRadtan(benchmark::State& state) { unprojectBench(state, *eurocCam0()); }
void BM_UnprojectKannalaBrandt(benchmark::State& state) { unprojectBench(state, *helmetFisheye()); }
void BM_ProjectRadtanWithJacobian(benchmark::State& state) { projectBench(state, *eurocCam0()); }
void BM_ProjectKannalaBrandtWithJacobian(benchmark::State& state) { projectBench(state, *helmetFisheye()); }
BENCHMARK(BM_UnprojectRadtan);
BENCHMARK(BM_UnprojectKannalaBrandt);
BENCHMARK(BM_ProjectRadtanWithJacobian);
BENCHMARK(BM_ProjectKannalaBrandtWithJacobian);

void BM_PreintegrateFrame(benchmark::State& state) {
  ImuConfig noise;
  noise.gyro_noise_density = 1.7e-4, noise.gyro_random_walk = 1.9e-5;
  noise.accel_noise_density = 2e-3, noise.accel_random_walk = 3e-3;
  std::vector<ImuSample> s(11);
  for (std::size_t k = 0; k < s.size(); ++k) {
    const double t = 0.005 * static_cast<double>(k);
    s[k] = {fromSeconds(t), Vec3(0.1 * std::sin(t), 0.2, -0.1), Vec3(0.3, -0.2 * std::cos(t), 9.81)};
  }
  const Vec3 ba(0.01, -0.02, 0.03), bg(0.001, 0.002, -0.001);
  for (auto _ : state) {
    Preintegration p(s[0], ba, bg, noise);
    for (std::size_t k = 1; k < s.size(); ++k) p.add(s[k]);
    benchmark::DoNotOptimize(p);
  }
}
BENCHMARK(BM_PreintegrateFrame)->Unit(benchmark::kNanosecond);

void BM_BearingFactorWithJacobians(benchmark::State& state) {
  const Vec3 host = Vec3(0.2, -0.1, 1).normalized(), target = Vec3(0.21, -0.1, 1).normalized();
  const BearingFactor f(host, target, 460.0, {0.001, Vec3(0.01, 0, 0)}, {-0.002, Vec3(0.012, 0.001, 0)});
  // Poses [p, q(xyzw)], extrinsic, inverse depth, time offset.
  const double ph[7] = {0, 0, 0, 0, 0, 0, 1}, pt[7] = {0.05, 0.01, 0, 0.01, 0.005, 0, 0.99994};
  const double ex[7] = {0.1, 0, 0.1, -0.5, 0.5, -0.5, 0.5}, rho[1] = {0.25}, td[1] = {0.0};
  const double* params[5] = {ph, pt, ex, rho, td};
  double r[2], j0[14], j1[14], j2[14], j3[2], j4[2];
  double* jac[5] = {j0, j1, j2, j3, j4};
  for (auto _ : state) {
    f.Evaluate(params, r, jac);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(j0);
  }
}
BENCHMARK(BM_BearingFactorWithJacobians)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
