#include <gtest/gtest.h>

#include <functional>
#include <map>
#include <random>
#include <set>

#include "mcvio/camera/models.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/core/thread_pool.hpp"
#include "mcvio/frontend/frontend.hpp"
#include "mcvio/frontend/ransac.hpp"
#include "mcvio/frontend/track_quality.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "mcvio/sim/scenario.hpp"
#include "emulated_engine.hpp"
#include "test_support.hpp"
#include "../../src/frontend/tracker_common.hpp"

using namespace mcvio;
namespace fs = std::filesystem;

namespace {

// Points all around a camera (up to 100 degrees off its axis: a 200-degree fisheye) seen
// from two poses; a share of the correspondences replaced by random bearings.
struct TwoViews {
  std::vector<Vec3> prev, curr;
  std::vector<bool> outlier;
  Mat3 R_prev_curr;
};

TwoViews fisheyeViews(double outlier_share, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  TwoViews v;
  const Pose T_prev_curr(so3::expQuat(Vec3(0.05, -0.08, 0.1)), Vec3(0.3, -0.1, 0.15));
  v.R_prev_curr = T_prev_curr.R();
  const Pose T_curr_prev = T_prev_curr.inverse();
  while (v.prev.size() < 300) {
    Vec3 d(u(rng), u(rng), u(rng));
    if (d.norm() > 1 || d.norm() < 0.1) continue;
    d.normalize();
    if (std::acos(d.z()) > 100.0 * M_PI / 180) continue;
    const Vec3 X = d * (1.0 + 6.0 * (u(rng) + 1) / 2);
    const Vec3 Xc = T_curr_prev * X;
    v.prev.push_back(X.normalized());
    if ((v.prev.size() % 100) < outlier_share * 100) {
      v.curr.push_back(Vec3(u(rng), u(rng), u(rng)).normalized());
      v.outlier.push_back(true);
    } else {
      // 0.3 px of noise at f = 300 px.
      v.curr.push_back((Xc.normalized() + Vec3(u(rng), u(rng), u(rng)) * (0.3 / 300)).normalized());
      v.outlier.push_back(false);
    }
  }
  return v;
}

// Runs a front-end over a simulated dataset (IMU included) and measures every frame-to-frame
// track against the true correspondence (range images + ground truth); `each` sees every
// camera's output.
// A built-in scenario cut short: its duration, texture size (texels) and map density, so that
// a test renders in seconds.
sim::Scenario shortScenario(const char* name, double duration_s, int texture_size, double map_density) {
  sim::Scenario sc = sim::loadScenario(name);
  sc.duration_s = duration_s;
  sc.scene.texture_size = texture_size;
  sc.map_density = map_density;
  return sc;
}

// Renders `sc` into a fresh temporary folder named after `tag`.
fs::path simulated(const sim::Scenario& sc, const char* tag) {
  const auto dir = test::tempDir(tag);
  sim::simulate(sc, dir);
  return dir;
}

// `seconds` of a built-in scenario's first camera, rendered into a folder named after `tag`
// and opened.
struct OneCamera {
  fs::path dir;
  Config cfg;
  EurocDataset ds;
};
OneCamera oneCameraOf(const char* scenario, double seconds, const char* tag) {
  sim::Scenario sc = shortScenario(scenario, seconds, 512, 1);
  sc.cameras.resize(1);
  const auto dir = simulated(sc, tag);
  Config cfg = configForDataset(dir, std::nullopt);
  EurocDataset ds = EurocDataset::open(dir, cfg);
  return {dir, std::move(cfg), std::move(ds)};
}

TrackQuality measureTracks(Frontend& fe, const EurocDataset& ds, const Config& cfg, const fs::path& dir,
                           const std::function<void(const CameraFeatures&)>& each = {}) {
  std::map<int, CameraFeatures> last;
  std::map<int, RangeImage> last_range;
  TrackQuality q;
  for (const auto& e : ds.events(EurocDataset::EventOrder::ImuCoversFrames)) {
    if (const auto* s = std::get_if<ImuSample>(&e)) {
      fe.addImu(*s);
      continue;
    }
    for (const auto& cf : fe.process(std::get<MultiCameraFrame>(e)).cameras) {
      const auto& cc = cfg.cameras[static_cast<std::size_t>(cf.camera)];
      RangeImage r;
      r.mm = readPng16(dir / "mav0" / cc.folder / "depth" / (std::to_string(cf.t) + ".png"), r.width, r.height);
      if (last.count(cf.camera))
        q.addTrackErrors(last[cf.camera], cf, last_range[cf.camera], *poseAt(ds.groundTruth(), last[cf.camera].t) * cc.T_body_cam,
                         *poseAt(ds.groundTruth(), cf.t) * cc.T_body_cam, *cc.makeModel());
      q.addFrame(cf, cc.width, cc.height);
      if (each) each(cf);
      last[cf.camera] = cf;
      last_range[cf.camera] = std::move(r);
    }
  }
  return q;
}

}  // namespace

TEST(Ransac, RejectsOutliersOnA200DegreeFisheye) {
  for (const bool prior : {true, false}) {
    const TwoViews v = fisheyeViews(0.3, prior ? 1 : 2);
    RansacOptions o;
    o.threshold_rad = 1.0 / 300;  // 1 px at f = 300
    o.max_iterations = prior ? 200 : 2000;
    const auto inl = ransacBearings(v.prev, v.curr, prior ? std::optional<Mat3>(v.R_prev_curr) : std::nullopt, o);
    int kept_inliers = 0, inliers = 0, kept_outliers = 0, outliers = 0;
    for (std::size_t i = 0; i < inl.size(); ++i) {
      if (v.outlier[i]) {
        ++outliers;
        kept_outliers += inl[i];
      } else {
        ++inliers;
        kept_inliers += inl[i];
      }
    }
    // A random bearing lands within 1 px of its epipolar plane with probability ~2/300.
    EXPECT_LE(kept_outliers, outliers / 20) << "prior " << prior;
    EXPECT_GE(kept_inliers, inliers * 95 / 100) << "prior " << prior;
    // Correspondences behind the image plane (beyond 90 degrees) are kept too.
    int behind = 0;
    for (std::size_t i = 0; i < inl.size(); ++i) behind += inl[i] && !v.outlier[i] && v.prev[i].z() < 0;
    EXPECT_GT(behind, 5) << "prior " << prior;
  }
}

TEST(Ransac, SameSeedSameVerdictAndEverySeedRejectsTheOutliers) {
  const TwoViews v = fisheyeViews(0.3, 7);
  RansacOptions o;
  o.threshold_rad = 1.0 / 300;
  o.max_iterations = 2000;
  const auto a = ransacBearings(v.prev, v.curr, std::nullopt, o), b = ransacBearings(v.prev, v.curr, std::nullopt, o);
  EXPECT_EQ(a, b);
  for (std::uint64_t seed = 2; seed < 12; ++seed) {
    o.seed = seed;
    const auto inl = ransacBearings(v.prev, v.curr, std::nullopt, o);
    int kept_outliers = 0, lost_inliers = 0;
    for (std::size_t i = 0; i < inl.size(); ++i) {
      if (v.outlier[i])
        kept_outliers += inl[i];
      else
        lost_inliers += !inl[i];
    }
    // As above: ~2/300 of the 90 random bearings pass by chance; 0.3 px noise against 1 px.
    EXPECT_LE(kept_outliers, 4) << "seed " << seed;
    EXPECT_LE(lost_inliers, 210 / 20) << "seed " << seed;
  }
}

// The minimum-distance grid against a brute-force search: random points, a cluster that
// overflows a cell's slots, queries inside, on and outside the image, and queries beside
// stored points (within two distances), for the default distance and one below the grid's
// smallest cell (8 px).
TEST(DistanceGrid, AnswersLikeABruteForceSearch) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-40, 792), uy(-40, 520), cluster(100, 110), unit(-1, 1);
  for (const double d : {30.0, 3.0}) {
    frontend_detail::DistanceGrid grid(d, 752, 480);
    for (int round = 0; round < 2; ++round) {
      grid.clear();
      std::vector<Vec2> pts;
      for (int i = 0; i < 120; ++i) pts.push_back({ux(rng), uy(rng)});
      // 20 within 10 px: past a cell's 16 slots at either distance.
      for (int i = 0; i < 20; ++i) pts.push_back({cluster(rng), cluster(rng)});
      for (const auto& p : pts) grid.add(p);
      const auto beside = [&](const Vec2& x) { return Vec2(x + 2 * d * Vec2(unit(rng), unit(rng))); };
      int near = 0;
      for (int q = 0; q < 4000; ++q) {
        const Vec2 p = q % 4 == 0 ? beside(pts[static_cast<std::size_t>(q / 4) % pts.size()]) : Vec2(ux(rng), uy(rng));
        bool truth = false;
        for (const auto& x : pts) truth |= (x - p).norm() < d;
        ASSERT_EQ(grid.near(p), truth) << "d " << d << " round " << round << " query " << p.transpose();
        near += truth;
      }
      EXPECT_GT(near, 200) << d;  // both answers were exercised
      EXPECT_LT(near, 3800) << d;
    }
    grid.clear();
    EXPECT_FALSE(grid.near(Vec2(105, 105)));
  }
}

// The grid compares squared distances in float (its slots hold the tracker's float pixels):
// rounding moves a squared distance of ~900 px^2 by ~1e-4 px^2 at most at these coordinates,
// a distance by ~2e-6 px, so queries 1e-3 px inside and outside the distance, in every
// direction, in the middle and at the far corner of the image (the largest coordinates, the
// coarsest floats), must be told apart.
TEST(DistanceGrid, TellsPointsAThousandthOfAPixelEitherSideOfTheDistance) {
  const double d = 30;
  frontend_detail::DistanceGrid grid(d, 752, 480);
  for (const Vec2& centre : {Vec2(376.25f, 240.5f), Vec2(720.75f, 450.125f), Vec2(3.5f, 2.25f)}) {
    grid.clear();
    grid.add(centre);
    for (int k = 0; k < 36; ++k) {
      const double a = k * M_PI / 18;
      const Vec2 dir(std::cos(a), std::sin(a));
      EXPECT_TRUE(grid.near(centre + (d - 1e-3) * dir)) << centre.transpose() << " angle " << k * 10;
      EXPECT_FALSE(grid.near(centre + (d + 1e-3) * dir)) << centre.transpose() << " angle " << k * 10;
    }
  }
}

// The usable area (a row's run of usable pixels kept as its ends) against the mask's own
// bytes: a disk (one run a row, empty rows above and below it), rows with holes, and pixels
// in, on and outside the image's 1 px margin.
TEST(UsableArea, AnswersLikeTheMask) {
  const int w = 120, h = 90;
  const PinholeRadtanCamera cam(w, h, 100, 100, 60, 45);
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(w) * h, 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double dx = x - 60, dy = y - 45;
      mask[static_cast<std::size_t>(y) * w + x] = dx * dx + dy * dy < 40.0 * 40.0 ? 255 : 0;
    }
  for (int y = 30; y < 40; ++y) mask[static_cast<std::size_t>(y) * w + 60] = 0;  // holes: two runs in these rows
  for (int y = 50; y < 52; ++y)
    for (int x = 0; x < w; ++x) mask[static_cast<std::size_t>(y) * w + x] = 255;  // whole rows
  const frontend_detail::UsableArea area(mask, w, h);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> ux(-3, w + 2), uy(-3, h + 2);
  int inside = 0;
  for (int q = 0; q < 20000; ++q) {
    const Vec2 p(ux(rng), uy(rng));
    bool truth = cam.inImage(p, 1.0);
    if (truth) truth = mask[static_cast<std::size_t>(std::lround(p.y())) * w + std::lround(p.x())] != 0;
    ASSERT_EQ(area.contains(cam, p), truth) << p.transpose();
    inside += truth;
  }
  EXPECT_GT(inside, 5000);
  EXPECT_LT(inside, 15000);
  // No mask: everything inside the margin.
  const frontend_detail::UsableArea all({}, w, h);
  EXPECT_TRUE(all.contains(cam, Vec2(1.0, 1.0)));
  EXPECT_FALSE(all.contains(cam, Vec2(0.5, 40.0)));
}

// The anchors' id table: every stored id found with its value, absent ids not, after
// rebuilds that grow and shrink it (ids as the tracker's: increasing, with gaps).
TEST(IdTable, FindsWhatWasStoredAndNothingElse) {
  frontend_detail::IdTable table;
  EXPECT_EQ(table.find(7), -1);  // never built
  std::mt19937 rng(12);
  for (const std::size_t n : {150u, 1000u, 3u, 0u, 200u}) {
    std::vector<std::pair<std::uint64_t, int>> pairs;
    std::uint64_t id = rng() % 100;
    for (std::size_t i = 0; i < n; ++i) {
      id += 1 + rng() % 5;
      pairs.emplace_back(id, static_cast<int>(rng() % 1000));
    }
    table.rebuild(pairs);
    std::vector<std::uint64_t> stored;
    for (const auto& [k, v] : pairs) {
      ASSERT_EQ(table.find(k), v) << "n " << n << " id " << k;
      stored.push_back(k);
    }
    for (std::uint64_t q = 0; q < id + 50; ++q) {
      if (!std::binary_search(stored.begin(), stored.end(), q)) {
        ASSERT_EQ(table.find(q), -1) << "n " << n << " id " << q;
      }
    }
  }
}

TEST(MaskErosion, EqualsABruteForceMinimumFilter) {
  // Random blobs of masked pixels; pixels outside the image count as usable.
  const int w = 53, h = 37;
  std::mt19937 rng(4);
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(w) * h, 255);
  for (int k = 0; k < 12; ++k) {
    const int cx = static_cast<int>(rng() % w), cy = static_cast<int>(rng() % h), r = static_cast<int>(rng() % 3);
    for (int y = std::max(0, cy - r); y <= std::min(h - 1, cy + r); ++y)
      for (int x = std::max(0, cx - r); x <= std::min(w - 1, cx + r); ++x) mask[static_cast<std::size_t>(y) * w + x] = 0;
  }
  for (int radius : {0, 1, 4, 11}) {
    const auto eroded = frontend_detail::erodedMask(mask, w, h, radius);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        bool ok = true;
        for (int v = std::max(0, y - radius); v <= std::min(h - 1, y + radius); ++v)
          for (int u = std::max(0, x - radius); u <= std::min(w - 1, x + radius); ++u) ok = ok && mask[static_cast<std::size_t>(v) * w + u];
        ASSERT_EQ(eroded[static_cast<std::size_t>(y) * w + x] != 0, ok) << "radius " << radius << " at " << x << "," << y;
      }
  }
  EXPECT_TRUE(frontend_detail::erodedMask({}, w, h, 5).empty());  // no mask stays none
}

// Both ways of ordering: lengths within the counting sort's span (1-6, many ties) and spread
// past it (a static scene's tracks live for thousands of frames), where a sort decides.
TEST(DistanceGrid, ThinningKeepsLongerTracksFirstInTheirOrder) {
  for (const int spread : {6, 5000}) {
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> ux(0, 752), uy(0, 480);
    std::uniform_int_distribution<int> len(1, 6);
    std::vector<Feature> f(300);
    for (std::size_t i = 0; i < f.size(); ++i)
      f[i].id = i, f[i].pixel = Vec2(ux(rng), uy(rng)), f[i].track_length = len(rng);
    f[7].track_length = spread;  // one old track
    std::vector<Feature> ref = f;
    std::stable_sort(ref.begin(), ref.end(),
                     [](const Feature& a, const Feature& b) { return a.track_length > b.track_length; });
    std::vector<Feature> expect;
    for (const auto& x : ref) {
      bool close = false;
      for (const auto& k : expect) close |= (k.pixel - x.pixel).norm() < 30;
      if (!close) expect.push_back(x);
    }
    frontend_detail::DistanceGrid grid(30, 752, 480);
    std::vector<std::uint32_t> order;
    std::vector<Feature> scratch;
    for (int twice = 0; twice < 2; ++twice) {  // a reused grid gives the same answer
      std::vector<Feature> got = f;
      frontend_detail::thinByDistance(got, grid, order, scratch);
      ASSERT_EQ(got.size(), expect.size());
      for (std::size_t i = 0; i < got.size(); ++i)
        EXPECT_EQ(got[i].id, expect[i].id) << "lengths to " << spread << ", " << i;
    }
  }
}

// Tracks on a wall 2 m ahead while the camera slides 0.12 m a frame along it (6 px a frame at
// f = 100): half of them follow their points exactly, half fall behind by a fifth of the
// distance their point moved. Their drift and the lag figures follow from that by hand.
TEST(TrackQuality, LagOfTracksThatFallBehindTheirPoints) {
  const PinholeRadtanCamera cam(200, 200, 100, 100, 100, 100);
  RangeImage range;
  range.width = range.height = 200;
  range.mm.resize(200 * 200);
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x) {
      const Vec3 b = *cam.unproject(Vec2(x, y));
      range.mm[static_cast<std::size_t>(y) * 200 + x] = static_cast<std::uint16_t>(std::lround(2000.0 / b.z()));
    }
  const std::vector<Vec2> starts = {{60, 60}, {80, 120}, {100, 90}, {120, 140}, {70, 150}, {140, 70}};
  TrackQuality q;
  CameraFeatures prev;
  for (int k = 0; k < 6; ++k) {
    CameraFeatures cf;
    for (std::size_t i = 0; i < starts.size(); ++i) {
      Feature f;
      f.id = i + 1;
      f.track_length = k + 1;
      const Vec2 truth = starts[i] - Vec2(6.0 * k, 0);  // the camera moves +x: the wall moves -x
      f.pixel = i % 2 == 0 ? truth : Vec2(starts[i] + 0.8 * (truth - starts[i]));
      cf.features.push_back(f);
    }
    if (k > 0)
      q.addTrackErrors(prev, cf, range, Pose(Mat3::Identity(), Vec3(0.12 * (k - 1), 0, 0)), Pose(Mat3::Identity(), Vec3(0.12 * k, 0, 0)),
                       cam);
    prev = cf;
  }
  // Every continued observation has moved more than 5 px (6 to 30 px): 5 frames x 6 tracks.
  const auto lag = q.trackLag();
  ASSERT_EQ(lag.count, 30u);
  // Range in whole millimetres: the true point is off by < 0.5 mm of 2 m, 2.5e-4 of the motion.
  EXPECT_NEAR(lag.mean_fraction, -0.1, 1e-3);
  EXPECT_DOUBLE_EQ(lag.behind_share, 0.5);
  EXPECT_DOUBLE_EQ(lag.ahead_share, 0.0);
  // Drift: 0 for the exact half, a fifth of 6k px for the others (k = 1..5: 1.2 ... 6 px).
  EXPECT_LT(q.trackDrift().median, 1.25);
  EXPECT_NEAR(q.trackDrift().p95, 6.0, 0.01);
}

// Occupancy by hand on a 160 x 80 image (cells 20 x 10 px): frame 1 has two new corners in
// cells (0,0) and (7,7); in frame 2 the first is tracked (length 2) and a new one appears in
// cell (3,2), the second is gone. Any feature: 2 and 2 of 64 cells; tracked ones: 0 and 1.
TEST(TrackQuality, OccupancyOfAllAndOfTrackedFeatures) {
  auto feature = [](std::uint64_t id, double x, double y, int length) {
    Feature f;
    f.id = id;
    f.pixel = Vec2(x, y);
    f.track_length = length;
    return f;
  };
  TrackQuality q;
  CameraFeatures f1, f2;
  f1.features = {feature(1, 5, 5, 1), feature(2, 155, 75, 1)};
  f2.features = {feature(1, 7, 6, 2), feature(3, 65, 25, 1)};
  q.addFrame(f1, 160, 80);
  q.addFrame(f2, 160, 80);
  EXPECT_DOUBLE_EQ(q.gridOccupancy(), 2.0 / 64.0);
  EXPECT_DOUBLE_EQ(q.gridOccupancyTracked(), 0.5 / 64.0);
  const auto cells = q.cellOccupancy();
  ASSERT_EQ(cells.size(), 64u);
  EXPECT_DOUBLE_EQ(cells[0], 1.0);            // (0,0) both frames
  EXPECT_DOUBLE_EQ(cells[7 * 8 + 7], 0.5);    // (7,7) first frame only
  EXPECT_DOUBLE_EQ(cells[2 * 8 + 3], 0.5);    // (3,2) second frame only
  double sum = 0;
  for (double c : cells) sum += c;
  EXPECT_DOUBLE_EQ(sum / 64.0, q.gridOccupancy());  // the mean over cells is the mean over frames
}

TEST(Ransac, EpipolarAngleIsZeroForTrueCorrespondences) {
  const Pose T(so3::expQuat(Vec3(0.1, 0.2, -0.1)), Vec3(0.5, 0.1, -0.2));
  const Vec3 X(1, -2, 4);
  const Vec3 a = X.normalized(), b = (T * X).normalized();
  EXPECT_LT(epipolarAngle(a, b, T.R(), T.p()), 1e-12);
  EXPECT_GT(epipolarAngle(a, (b + Vec3(0, 0.01, 0)).normalized(), T.R(), T.p()), 1e-3);
}

TEST(Gyro, IntegrationOfAConstantRate) {
  std::deque<ImuSample> imu;
  const Vec3 w(0.2, -0.5, 1.0);
  for (int i = 0; i <= 100; ++i) imu.push_back({i * 5'000'000LL, w, Vec3::Zero()});
  const auto R = integrateGyro(imu, 12'000'000, 262'000'000);
  ASSERT_TRUE(R);
  EXPECT_LT((so3::log(*R) - w * 0.25).norm(), 1e-12);
  EXPECT_FALSE(integrateGyro(imu, -1, 10));          // before the first sample
  EXPECT_FALSE(integrateGyro(imu, 0, 600'000'000));  // after the last
}

TEST(ThreadPoolTest, RunsEveryIndexOnceAndPropagatesErrors) {
  ThreadPool pool(3);
  for (int round = 0; round < 50; ++round) {
    std::vector<int> hits(17, 0);
    pool.parallelFor(hits.size(), [&](std::size_t i) { ++hits[i]; });
    for (int h : hits) ASSERT_EQ(h, 1);
  }
  EXPECT_THROW(pool.parallelFor(4, [](std::size_t i) { if (i == 2) throw std::runtime_error("x"); }), std::runtime_error);
}

TEST(CpuTracker, RealStandingEurocFrames) {
  // The first 4.7 s of V1_01: the drone stands on the ground. At least 90% of the first
  // frame's features must survive all 95 frames. The scene is not perfectly still in the
  // image: the ground truth turns by 0.15 degrees and moves 2 mm over these frames, and both
  // trackers measure a median displacement of ~1.7 px. So the drift bound is taken from the
  // independent reference: the cpu backend's median displacement must agree with the
  // OpenCV (VINS-Mono) tracker's to 0.2 px, and stay below 2.5 px.
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  const Config cfg = importEurocDataset(dir);
  EurocReaderOptions ro;
  ro.cameras = {0};
  const EurocDataset ds = EurocDataset::open(dir, cfg, ro);
  ASSERT_EQ(ds.frames().size(), 95u);
  std::map<std::string, double> median_drift;
  for (const std::string backend : {"cpu", "opencv"}) {
    Frontend fe(cfg, {0}, backend, 1);
    std::map<std::uint64_t, Vec2> first;
    FrontendFrame last;
    for (const auto& e : ds.events(EurocDataset::EventOrder::ImuCoversFrames)) {
      if (const auto* s = std::get_if<ImuSample>(&e)) {
        fe.addImu(*s);
        continue;
      }
      last = fe.process(std::get<MultiCameraFrame>(e));
      if (first.empty())
        for (const auto& f : last.cameras[0].features) first[f.id] = f.pixel;
    }
    // The first frame holds at least 60 corners 30 px apart (opencv fills its 150).
    ASSERT_GE(first.size(), 60u) << backend;
    std::vector<double> drift;
    for (const auto& f : last.cameras[0].features)
      if (auto it = first.find(f.id); it != first.end()) drift.push_back((f.pixel - it->second).norm());
    EXPECT_GE(drift.size(), first.size() * 9 / 10) << backend;
    median_drift[backend] = summarize(drift).median;
    EXPECT_LT(median_drift[backend], 2.5) << backend;
  }
  EXPECT_NEAR(median_drift["cpu"], median_drift["opencv"], 0.2);
}

TEST(Frontend, SimulatedSequenceTracksWithSubpixelError) {
  // A short simulated two-camera sequence: the cpu backend's frame-to-frame tracks against
  // the true correspondences (range images + ground truth). At 752x480 a correct track is
  // within a few tenths of a pixel; the median must be below 0.3 px and outliers rare.
  sim::Scenario sc = shortScenario("euroc-like", 1.5, 512, 1);
  const auto dir = simulated(sc, "frontend_sim");
  const Config cfg = configForDataset(dir, std::nullopt);
  const EurocDataset ds = EurocDataset::open(dir, cfg);
  Frontend fe(cfg, {}, "cpu", 2);
  std::set<std::uint64_t> ids0, ids1;
  const TrackQuality q = measureTracks(fe, ds, cfg, dir, [&](const CameraFeatures& cf) {
    for (const auto& f : cf.features) (cf.camera == 0 ? ids0 : ids1).insert(f.id);
  });
  ASSERT_TRUE(q.hasTrackErrors());
  EXPECT_GT(q.trackError().count, 500u);
  EXPECT_LT(q.trackError().median, 0.3);
  EXPECT_LT(q.outlierRate(), 0.02);
  EXPECT_GT(q.features().mean, 50);
  // Feature ids are unique over both cameras.
  for (auto id : ids0) EXPECT_FALSE(ids1.count(id));
  fs::remove_all(dir);
}

// The tracker around the CPU engine and around the CUDA engine run by the CPU emulator, fed
// the same images with the true rotation as the gyro's: how many of the second's features
// have the same id at the same pixel (to 0.05 px) in the first.
struct EngineAgreement {
  std::size_t features = 0, same = 0, refreshed = 0;
};
EngineAgreement cpuAgainstEmulatedCuda(const OneCamera& run, const std::string& profile) {
  const CameraConfig& cc = run.cfg.cameras[0];
  FrontendOptions options = run.cfg.frontend;
  EXPECT_TRUE(applyFrontendProfile(options, profile));
  auto setup = [&] {
    TrackerSetup s;
    s.model = cc.makeModel();
    s.options = options;
    s.ids = std::make_shared<FeatureIdSource>();
    return s;
  };
  auto cpu = makeEngineTracker(setup(), fe::makeCpuEngine());
  auto gpu = makeEngineTracker(setup(), fe::makeEmulatedCudaEngine());
  std::optional<Pose> last;
  EngineAgreement r;
  for (const auto& frame : run.ds.frames()) {
    const auto& im = frame.images[0];
    if (!im) continue;
    const ImageU8Ptr img = decodeCalibratedImage(*im, cc);
    const Pose T_wc = *poseAt(run.ds.groundTruth(), im->t) * cc.T_body_cam;
    std::optional<Mat3> R;
    if (last) R = last->R().transpose() * T_wc.R();
    const CameraFeatures a = cpu->track(*img, im->t, R, true), b = gpu->track(*img, im->t, R, true);
    std::map<std::uint64_t, Vec2> at;
    for (const auto& f : a.features) at[f.id] = f.pixel;
    for (const auto& f : b.features) {
      ++r.features;
      const auto it = at.find(f.id);
      r.same += it != at.end() && (it->second - f.pixel).norm() < 0.05;
    }
    r.refreshed += b.new_features > 0 && a.new_features > 0;
    last = T_wc;
  }
  return r;
}

TEST(CudaTracker, TheCudaEngineRunByTheEmulatorTracksAsTheCpuEngineDoes) {
  // The whole tracker — prediction, masks, RANSAC, spacing, quad-tree, anchors — around the
  // CUDA engine's kernels against the same tracker around the CPU engine: on euroc-like
  // (pinhole, no mask) in both profiles (the fast one: no anchors, the backward check on
  // level 1) and on the helmet's 190-degree fisheye (the image circle's mask goes to the
  // device, Harris honours it there). The engines' results differ by float rounding (sums in
  // another order: LK within 0.05 px, Harris responses to 1e-5), which can flip a tie between
  // two corners; so nearly every feature, not every one, must have the same id at the same
  // pixel in both (on these sequences all do: 150 features in each of 21 and 15 frames).
  for (const auto& [scenario, seconds, profile, min_features] :
       {std::tuple{"euroc-like", 1.0, "accurate", 2000u}, std::tuple{"euroc-like", 1.0, "fast", 2000u},
        std::tuple{"helmet-fisheye", 0.6, "accurate", 1000u}}) {
    const OneCamera run = oneCameraOf(scenario, seconds, "frontend_cuda_emulated");
    const EngineAgreement r = cpuAgainstEmulatedCuda(run, profile);
    EXPECT_GT(r.features, min_features) << scenario << " " << profile;
    EXPECT_GT(r.refreshed, 5u) << scenario << " " << profile;  // new corners were detected and selected along the way
    EXPECT_GE(static_cast<double>(r.same), 0.97 * static_cast<double>(r.features))
        << scenario << " " << profile << ": " << r.same << " of " << r.features;
    fs::remove_all(run.dir);
  }
}

TEST(Frontend, AWrongGyroRotationDoesNotEndTheTracks) {
  // One gyro sample of 30 rad/s (within the gyro's range, so it is integrated) turns the
  // rotation between two frames by ~8.6 deg that did not happen. LK started from where that
  // rotation puts the features and RANSAC judging against it ended all but one of ~105
  // tracks; the tracker now takes such a step again from the old pixels without the rotation.
  const auto [dir, cfg, ds] = oneCameraOf("euroc-like", 1.5, "frontend_gyro_glitch");
  const Timestamp t_glitch = ds.frames().front().t + fromSeconds(0.73);
  Frontend fe(cfg, {}, "cpu", 1);
  fe.setGyroBias(ds.groundTruth().front().bias_gyro);  // as mcvio run does: RANSAC takes the rotation as its prior
  std::set<std::uint64_t> before;
  double survived = -1;
  bool glitched = false;
  for (auto e : ds.events(EurocDataset::EventOrder::ImuCoversFrames)) {
    if (auto* s = std::get_if<ImuSample>(&e)) {
      if (!glitched && s->t >= t_glitch) s->gyro.z() += 30.0, glitched = true;
      fe.addImu(*s);
      continue;
    }
    const auto& frame = std::get<MultiCameraFrame>(e);
    const FrontendFrame out = fe.process(frame);
    std::set<std::uint64_t> ids;
    for (const auto& f : out.cameras.at(0).features) ids.insert(f.id);
    if (frame.t > t_glitch && survived < 0) {
      int kept = 0;
      for (auto id : before) kept += ids.count(id);
      survived = static_cast<double>(kept) / static_cast<double>(before.size());
    }
    before = std::move(ids);
  }
  ASSERT_TRUE(glitched);
  // Frame to frame, ~90 % of the tracks survive on this sequence; the glitch may cost a few.
  EXPECT_GT(survived, 0.7);
  fs::remove_all(dir);
}

TEST(Frontend, AnchoredTracksDoNotAccumulateTheirSteps) {
  // The same simulated sequence tracked twice: frame to frame only, and refined against each
  // track's first patch. A track's drift (its pixel against the true projection of the point
  // it started on) is a sum of step errors without anchors and bounded with them: on 15 s of
  // euroc-like the medians were 1.04 and 0.32 px, the p95s 5.4 and 2.3 px. On this shorter
  // sequence (shorter tracks, less to accumulate) the anchored median must be below 0.7x the
  // other and its p95 lower, while the step error stays as small.
  sim::Scenario sc = shortScenario("euroc-like", 3, 512, 1);
  sc.cameras.resize(1);
  const auto dir = simulated(sc, "frontend_anchor");
  Config cfg = configForDataset(dir, std::nullopt);
  const EurocDataset ds = EurocDataset::open(dir, cfg);
  Summary drift[2], step[2];
  for (const bool anchored : {false, true}) {
    cfg.frontend.anchor_refinement = anchored;
    Frontend fe(cfg, {}, "cpu", 1);
    const TrackQuality q = measureTracks(fe, ds, cfg, dir);
    drift[anchored] = q.trackDrift();
    step[anchored] = q.trackError();
  }
  ASSERT_GT(drift[0].count, 1000u);
  EXPECT_LT(drift[1].median, 0.7 * drift[0].median) << drift[1].median << " vs " << drift[0].median;
  EXPECT_LT(drift[1].p95, drift[0].p95);
  EXPECT_LT(step[1].median, 0.3);
  fs::remove_all(dir);
}

TEST(Frontend, FisheyeMaskKeepsFeaturesInsideTheImageCircle) {
  // A 180-degree fisheye lens whose image circle (radius 150 px x 90 deg = 236 px) leaves the
  // sides and corners black: no feature may sit there, nor its patch reach there.
  sim::Scenario sc = shortScenario("euroc-like", 0.5, 256, 1);
  sc.write_depth = false;
  sc.cameras.resize(1);
  sc.cameras[0].model = CameraModelType::KannalaBrandt;
  sc.cameras[0].intrinsics = {150, 150, 376, 240};
  sc.cameras[0].distortion = {0, 0, 0, 0};
  sc.cameras[0].fov_deg = 180;
  const auto dir = simulated(sc, "frontend_mask");
  const Config cfg = configForDataset(dir, std::nullopt);
  const auto model = cfg.cameras[0].makeModel();
  const auto mask = model->validMask();
  // Distance of a pixel to the nearest black one (Chebyshev, brute force over the image).
  std::vector<std::pair<int, int>> black;
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 752; ++x)
      if (!mask[static_cast<std::size_t>(y) * 752 + x]) black.emplace_back(x, y);
  ASSERT_FALSE(black.empty());
  auto distance = [&](int x, int y) {
    int d = 1 << 20;
    for (const auto& [bx, by] : black) d = std::min(d, std::max(std::abs(bx - x), std::abs(by - y)));
    return d;
  };
  const FrontendOptions o;
  const int patch = std::max(o.lk_window, o.anchor_window) / 2 + 2;  // the tracker's patch reach
  Frontend fe(cfg, {}, "cpu", 1);
  const EurocDataset ds = EurocDataset::open(dir, cfg);
  std::size_t seen = 0, born = 0;
  for (const auto& f : ds.frames())
    for (const auto& cf : fe.process(f).cameras)
      for (const auto& feat : cf.features) {
        ++seen;
        const int x = static_cast<int>(std::lround(feat.pixel.x())), y = static_cast<int>(std::lround(feat.pixel.y()));
        ASSERT_NE(mask[static_cast<std::size_t>(y) * 752 + x], 0) << feat.pixel.transpose();
        // No patch reaches into the black ring (its static edge would hold the track back);
        // new corners keep the wider detection margin (level-1 cells: up to 2 px nearer).
        const int d = distance(x, y);
        EXPECT_GE(d, patch) << feat.pixel.transpose();
        if (feat.track_length == 1) {
          ++born;
          EXPECT_GE(d, o.detection_margin_px - 2) << feat.pixel.transpose();
        }
      }
  EXPECT_GT(seen, 100u);
  EXPECT_GT(born, 50u);
  fs::remove_all(dir);
}

TEST(Frontend, FisheyeTracksKeepUpWithTheirPointsNearTheImageCircle) {
  // The helmet rig's 190-degree lenses: the image ends at a black ring whose edge does not
  // move. Patches that reached it held their tracks back (15 s: the back camera's tracks fell
  // behind their points by 2.3 % of their motion, 2.4 % of steps > 2 px off); with the mask
  // eroded by the patch's reach and new corners 30 px clear, by 0.09 % (true tracks with
  // their noise: 0.01-0.02 %). On these 3 s the mean lag is +0.06 % (907 samples), with new
  // corners allowed up to the patch margin -0.33 %: it must stay within 0.3 %, outliers rare.
  sim::Scenario sc = shortScenario("helmet-fisheye", 3.0, 512, 1);
  const auto dir = simulated(sc, "frontend_fisheye_lag");
  const Config cfg = configForDataset(dir, std::nullopt);
  const EurocDataset ds = EurocDataset::open(dir, cfg);
  Frontend fe(cfg, {}, "cpu", 2);
  std::size_t frames = 0, rotated = 0;
  const TrackQuality q = measureTracks(fe, ds, cfg, dir, [&](const CameraFeatures& cf) { ++frames, rotated += cf.gyro_rotation; });
  const auto lag = q.trackLag();
  EXPECT_GT(lag.count, 500u);
  EXPECT_LT(std::abs(lag.mean_fraction), 3e-3);
  EXPECT_LT(q.outlierRate(), 0.01);
  // The 24.5 Hz frames lie between the 200 Hz IMU's samples (on its grid once every 49
  // frames): held until the IMU covers them, every frame but each camera's first has the
  // gyro's rotation; fed in plain time order, none of the first ten has.
  EXPECT_EQ(rotated, frames - 2);
  Frontend plain(cfg, {}, "cpu", 2);
  std::size_t plain_frames = 0, plain_rotated = 0;
  for (const auto& e : ds.events()) {
    if (const auto* s = std::get_if<ImuSample>(&e)) {
      plain.addImu(*s);
      continue;
    }
    if (plain_frames >= 20) break;
    for (const auto& cf : plain.process(std::get<MultiCameraFrame>(e)).cameras) ++plain_frames, plain_rotated += cf.gyro_rotation;
  }
  EXPECT_EQ(plain_frames, 20u);
  EXPECT_EQ(plain_rotated, 0u);
  fs::remove_all(dir);
}

TEST(Frontend, GroundTruthBackendGivesTheTrueTracksWithItsNoise) {
  sim::Scenario sc = shortScenario("euroc-like", 0.6, 128, 300);
  const auto dir = simulated(sc, "frontend_gt");
  Config cfg = configForDataset(dir, std::nullopt);
  const EurocDataset ds = EurocDataset::open(dir, cfg);
  for (const double sigma : {0.0, 0.5}) {
    cfg.frontend.groundtruth_noise_px = sigma;
    Frontend fe(cfg, {}, "groundtruth", 1, dir);
    const TrackQuality q = measureTracks(fe, ds, cfg, dir);
    ASSERT_GT(q.trackError().count, 1000u) << sigma;
    if (sigma == 0.0) {
      // Exact tracks, up to the range image's 1 mm rounding and interpolation.
      EXPECT_LT(q.trackError().p95, 0.05);
      // True tracks do not drift from the point they started on.
      ASSERT_GT(q.trackDrift().count, 300u);  // tracks followed from their first observation
      EXPECT_LT(q.trackDrift().p95, 0.05);
    } else {
      // Both ends carry independent noise: the 2D difference is Rayleigh with scale
      // sigma*sqrt(2), median 1.177 * 0.707 = 0.83 px, p95 2.448 * 0.707 = 1.73 px.
      EXPECT_NEAR(q.trackError().median, 0.83, 0.1);
      EXPECT_NEAR(q.trackError().p95, 1.73, 0.2);
      // Drift compares the noisy pixel with the true projection of the point under the first
      // noisy pixel: the first pixel's noise carries over (near 1:1 over 0.6 s) and the
      // current one's adds, independently: the same Rayleigh law, median 0.83 px.
      EXPECT_NEAR(q.trackDrift().median, 0.83, 0.15);
    }
    EXPECT_GT(q.features().mean, 100);
    EXPECT_GT(q.trackLength().mean, 3);
  }
  {
    // Correlated noise, rho = 0.9: each pixel still has sigma = 0.5 px, but a step's error is
    // e_k - e_(k-1) = (rho - 1) e_(k-1) + sqrt(1 - rho^2) sigma n_k, of variance 2 sigma^2
    // (1 - rho) per axis: Rayleigh with scale 0.5 sqrt(0.2) = 0.224 px, median 0.263 px. A new
    // track's first step has it too (its first error is drawn at the stationary sigma).
    cfg.frontend.groundtruth_noise_px = 0.5;
    cfg.frontend.groundtruth_noise_correlation = 0.9;
    Frontend fe(cfg, {}, "groundtruth", 1, dir);
    const TrackQuality q = measureTracks(fe, ds, cfg, dir);
    ASSERT_GT(q.trackError().count, 1000u);
    EXPECT_NEAR(q.trackError().median, 0.263, 0.04);
    EXPECT_NEAR(q.trackError().p95, 2.448 * 0.224, 0.08);
    cfg.frontend.groundtruth_noise_correlation = 0.0;
  }
  EXPECT_THROW(Frontend(cfg, {}, "groundtruth", 1), Error);  // needs the dataset
  fs::remove_all(dir);
}

TEST(Frontend, BadInputIsReported) {
  Config cfg = sim::scenarioConfig(sim::loadScenario("mono"));
  EXPECT_THROW(Frontend(cfg, {3}, "cpu"), Error);
  EXPECT_THROW(Frontend(cfg, {}, "vpi"), Error);
  EXPECT_THROW(Frontend(cfg, {}, "cuda"), Error);  // no CUDA backend in this build: a clear error
  {
    // The affine LK refinement is the cpu engine's only: cuda refuses it by its key (before
    // looking for a device, so on any machine), auto takes the cpu backend.
    Config affine = cfg;
    affine.frontend.lk_affine_iterations = 2;
    try {
      Frontend(affine, {}, "cuda");
      ADD_FAILURE() << "the cuda backend accepted frontend.lk_affine_iterations";
    } catch (const Error& e) {
      EXPECT_EQ(e.where(), "frontend.lk_affine_iterations");
    }
    EXPECT_EQ(Frontend(affine, {}, "auto", 1).backend(), "cpu");
  }
  Frontend fe(cfg, {}, "cpu", 1);
  MultiCameraFrame frame;
  frame.t = 1;
  frame.images.push_back(CameraImage{0, 1, LazyImage::fromImage(ImageU8(100, 100, 3))});
  // An image not of the calibrated size is skipped (a warning names it), the frame goes on
  // without that camera.
  EXPECT_TRUE(fe.process(frame).cameras.empty());
  frame.images[0]->image = LazyImage::fromImage(ImageU8(cfg.cameras[0].width, cfg.cameras[0].height, 3));
  EXPECT_EQ(fe.process(frame).cameras.size(), 1u);
  fe.addImu({10, Vec3::Zero(), Vec3::Zero()});
  EXPECT_THROW(fe.addImu({5, Vec3::Zero(), Vec3::Zero()}), Error);
}

TEST(Frontend, AnImageThatRepeatsThePreviousOneIsLeftOut) {
  // A stalled driver hands out its last image again: the same bytes in a new buffer. Tracked,
  // it would say nothing moved; it is left out of the frame (counted, with a warning), and the
  // next new image is tracked from the last real one.
  Config cfg = sim::scenarioConfig(sim::loadScenario("mono"));
  const int w = cfg.cameras[0].width, h = cfg.cameras[0].height;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> grey(20, 235);
  std::vector<double> cells(static_cast<std::size_t>((w / 8 + 2) * (h / 8 + 2)));
  for (auto& c : cells) c = grey(rng);
  // Blobs 8 px across (bilinear between random cell values), shifted by `dx` px.
  auto texture = [&](double dx) {
    ImageU8 im(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double u = (x + dx) / 8.0 + 1, v = y / 8.0;
        const int i = static_cast<int>(u), j = static_cast<int>(v);
        const double a = u - i, b = v - j;
        auto c = [&](int ci, int cj) { return cells[static_cast<std::size_t>(cj * (w / 8 + 2) + ci)]; };
        const double val = (1 - a) * (1 - b) * c(i, j) + a * (1 - b) * c(i + 1, j) + (1 - a) * b * c(i, j + 1) + a * b * c(i + 1, j + 1);
        im.pixels[static_cast<std::size_t>(y * w + x)] = static_cast<std::uint8_t>(val);
      }
    return im;
  };
  Frontend fe(cfg, {}, "cpu", 1);
  auto frameAt = [](Timestamp t, ImageU8 image) {
    MultiCameraFrame f;
    f.t = t;
    f.images.push_back(CameraImage{0, t, LazyImage::fromImage(std::move(image))});
    return f;
  };
  const ImageU8 first = texture(0);
  const FrontendFrame a = fe.process(frameAt(fromMillis(50), first));
  ASSERT_EQ(a.cameras.size(), 1u);
  ASSERT_GT(a.cameras[0].features.size(), 50u);
  EXPECT_TRUE(fe.process(frameAt(fromMillis(100), first)).cameras.empty());  // a copy: new buffer, same bytes
  EXPECT_TRUE(fe.process(frameAt(fromMillis(150), first)).cameras.empty());
  EXPECT_EQ(fe.repeatedImages(), 2u);
  const FrontendFrame b = fe.process(frameAt(fromMillis(200), texture(1.5)));
  ASSERT_EQ(b.cameras.size(), 1u);
  int tracked = 0;
  for (const auto& f : b.cameras[0].features) tracked += f.track_length == 2;
  EXPECT_GT(tracked, static_cast<int>(a.cameras[0].features.size()) / 2);
  EXPECT_EQ(fe.repeatedImages(), 2u);
  // A black-out (a lens cap, an exposure gone to zero): the first black image ends every
  // track and its detection finds nothing; the ones after it repeat it and are left out. The
  // first textured image after it gives a full set of corners at once, not some frames later
  // (the detection that found nothing is not taken as the view having no corners).
  const FrontendFrame black = fe.process(frameAt(fromMillis(250), ImageU8(w, h, 0)));
  ASSERT_EQ(black.cameras.size(), 1u);
  EXPECT_TRUE(black.cameras[0].features.empty());
  for (int k = 0; k < 5; ++k) EXPECT_TRUE(fe.process(frameAt(fromMillis(300 + 50 * k), ImageU8(w, h, 0))).cameras.empty());
  const FrontendFrame back = fe.process(frameAt(fromMillis(600), texture(3.0)));
  ASSERT_EQ(back.cameras.size(), 1u);
  EXPECT_GT(back.cameras[0].features.size(), 50u);
  EXPECT_EQ(back.cameras[0].new_features, static_cast<int>(back.cameras[0].features.size()));
}
