#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <sstream>

#include "mcvio/camera/models.hpp"
#include "mcvio/core/error.hpp"
#include "test_support.hpp"

using namespace mcvio;

namespace {

struct Vectors {
  std::vector<std::string> header;
  std::vector<std::pair<Vec3, Vec2>> rows;
};

Vectors readVectors(const std::filesystem::path& p) {
  Vectors v;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line[0] == '#') {
      v.header.push_back(line);
      continue;
    }
    std::istringstream is(line);
    Vec3 X;
    Vec2 uv;
    is >> X.x() >> X.y() >> X.z() >> uv.x() >> uv.y();
    v.rows.emplace_back(X, uv);
  }
  return v;
}

// Numbers that follow `key` (up to the next ']' or the end of the line) in the header.
std::vector<double> headerNumbers(const Vectors& v, const std::string& key) {
  for (const auto& line : v.header) {
    const auto pos = line.find(key);
    if (pos == std::string::npos) continue;
    std::string rest = line.substr(pos + key.size());
    if (const auto eq = rest.find('='); eq != std::string::npos) rest = rest.substr(eq + 1);
    if (const auto open = rest.find('['); open != std::string::npos && open < 3) {
      rest = rest.substr(open + 1, rest.find(']') - open - 1);
    } else {
      rest = rest.substr(0, rest.find(','));
    }
    // Numbers separated by spaces, commas or brackets.
    for (char& ch : rest)
      if (ch == ',' || ch == '[' || ch == ']') ch = ' ';
    std::vector<double> out;
    std::istringstream is(rest);
    for (double x; is >> x;) out.push_back(x);
    return out;
  }
  ADD_FAILURE() << "header key '" << key << "' not found";
  return {};
}

void expectReproduces(const CameraModel& cam, const Vectors& v) {
  ASSERT_GT(v.rows.size(), 100u);
  double worst = 0;
  for (const auto& [X, uv] : v.rows) {
    const auto px = cam.project(X);
    ASSERT_TRUE(px.has_value()) << X.transpose();
    worst = std::max(worst, (*px - uv).norm());
  }
  EXPECT_LT(worst, 1e-6) << cam.describe();
}

// project(unproject(pixel)) over a grid covering the image.
void expectRoundTrip(const CameraModel& cam, double min_valid_fraction) {
  int valid = 0, total = 0;
  double worst = 0;
  for (int y = 0; y < cam.height(); y += 3) {
    for (int x = 0; x < cam.width(); x += 3) {
      ++total;
      const Vec2 px(x + 0.25, y + 0.5);
      const auto b = cam.unproject(px);
      if (!b) continue;
      ASSERT_NEAR(b->norm(), 1.0, 1e-12);
      const auto back = cam.project(*b);
      ASSERT_TRUE(back.has_value()) << cam.describe() << " pixel " << px.transpose();
      worst = std::max(worst, (*back - px).norm());
      ++valid;
    }
  }
  EXPECT_LT(worst, 1e-6) << cam.describe();
  EXPECT_GE(double(valid) / total, min_valid_fraction) << cam.describe();
}

// d(pixel)/d(point) against central differences; step 1e-6 |p| gives truncation error
// ~1e-12 |f'''| and rounding ~1e-16 |f| / 1e-6, both far below the 1e-6 tolerance.
void expectJacobians(const CameraModel& cam, double max_angle) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  int checked = 0;
  for (int k = 0; k < 2000 && checked < 200; ++k) {
    Vec3 p(u(rng), u(rng), u(rng));
    if (std::acos(p.normalized().z()) > max_angle) continue;
    p *= 1.0 + 4.0 * (u(rng) + 1.0);
    Mat23 J;
    const auto uv = cam.project(p, &J);
    if (!uv) continue;
    const double h = 1e-6 * p.norm();
    Mat23 num;
    bool ok = true;
    for (int i = 0; i < 3; ++i) {
      const Vec3 e = Vec3::Unit(i) * h;
      const auto a = cam.project(p + e), b = cam.project(p - e);
      if (!a || !b) { ok = false; break; }
      num.col(i) = (*a - *b) / (2 * h);
    }
    if (!ok) continue;
    EXPECT_LT((num - J).norm(), 1e-6 * std::max(1.0, J.norm())) << cam.describe() << " at " << p.transpose();
    EXPECT_LT((*uv - *cam.project(p)).norm(), 1e-12);
    ++checked;
  }
  EXPECT_GE(checked, 100) << cam.describe();
}

std::unique_ptr<CameraModel> euroc() {
  return makeCameraModel(CameraModelType::PinholeRadtan, {458.654, 457.296, 367.215, 248.375},
                         {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05}, 752, 480);
}
std::unique_ptr<CameraModel> tumviKb() {
  return makeCameraModel(CameraModelType::KannalaBrandt, {190.97847715128717, 190.9733070521226, 254.93170605935475, 256.8974428996504},
                         {0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182}, 512, 512);
}
std::unique_ptr<CameraModel> meiIllustrative() {
  return makeCameraModel(CameraModelType::Mei, {1.2, 600, 600, 640, 512}, {-0.2, 0.05, 0.001, -0.0005}, 1280, 1024);
}
std::unique_ptr<CameraModel> eurocDs() {
  return makeCameraModel(CameraModelType::DoubleSphere,
                         {349.7560023050409, 348.72454229977035, 365.89440762590147, 249.32995565708703, -0.2409573942178872, 0.566996899163044},
                         {}, 752, 480);
}
std::unique_ptr<CameraModel> eurocEucm() {
  return makeCameraModel(CameraModelType::Eucm,
                         {460.76484651566466, 459.4051018049483, 365.8937161309615, 249.33499869752444, 0.5903365915227143, 1.127468196965374},
                         {}, 752, 480);
}

}  // namespace

TEST(CameraVectors, RadtanMatchesOpenCv) {
  MCVIO_REQUIRE_SHARED(path, "camera-vectors/radtan_euroc_cam0_opencv.txt");
  const auto v = readVectors(path);
  auto cam = makeCameraModel(CameraModelType::PinholeRadtan, headerNumbers(v, "intrinsics fx fy cx cy"),
                             headerNumbers(v, "distortion k1 k2 p1 p2"), 752, 480);
  expectReproduces(*cam, v);
}

TEST(CameraVectors, KannalaBrandtMatchesOpenCvFisheye) {
  MCVIO_REQUIRE_SHARED(path, "camera-vectors/kb4_tumvi_cam0_opencv_fisheye.txt");
  const auto v = readVectors(path);
  auto cam = makeCameraModel(CameraModelType::KannalaBrandt, headerNumbers(v, "intrinsics fx fy cx cy"),
                             headerNumbers(v, "distortion k1 k2 k3 k4"), 512, 512);
  expectReproduces(*cam, v);
}

TEST(CameraVectors, MeiMatchesOpenCvOmnidir) {
  MCVIO_REQUIRE_SHARED(path, "camera-vectors/mei_illustrative_opencv_omnidir.txt");
  const auto v = readVectors(path);
  std::vector<double> in = headerNumbers(v, "xi");
  for (double x : headerNumbers(v, "gamma1 gamma2 u0 v0")) in.push_back(x);
  auto cam = makeCameraModel(CameraModelType::Mei, in, headerNumbers(v, "k1 k2 p1 p2"), 1280, 1024);
  expectReproduces(*cam, v);
}

TEST(CameraVectors, DoubleSphereMatchesPaperEquations) {
  MCVIO_REQUIRE_SHARED(path, "camera-vectors/ds_euroc_cam0_numpy.txt");
  const auto v = readVectors(path);
  auto cam = makeCameraModel(CameraModelType::DoubleSphere, headerNumbers(v, "params fx fy cx cy xi alpha"), {}, 752, 480);
  expectReproduces(*cam, v);
}

TEST(CameraVectors, EucmMatchesPaperEquations) {
  MCVIO_REQUIRE_SHARED(path, "camera-vectors/eucm_euroc_cam0_numpy.txt");
  const auto v = readVectors(path);
  auto cam = makeCameraModel(CameraModelType::Eucm, headerNumbers(v, "params fx fy cx cy alpha beta"), {}, 752, 480);
  expectReproduces(*cam, v);
}

TEST(CameraModels, RoundTripOverTheImage) {
  expectRoundTrip(*euroc(), 0.999);
  expectRoundTrip(*tumviKb(), 0.999);
  // xi = 1.2 limits the image circle to |m| < 1/sqrt(xi^2-1): ~720 px from the centre, so
  // the corners of the 1280x1024 image (820 px away) have no ray.
  expectRoundTrip(*meiIllustrative(), 0.95);
  expectRoundTrip(*eurocDs(), 0.999);
  expectRoundTrip(*eurocEucm(), 0.999);
}

TEST(CameraModels, JacobiansMatchCentralDifferences) {
  expectJacobians(*euroc(), 0.9);
  expectJacobians(*tumviKb(), 1.5);
  expectJacobians(*meiIllustrative(), 2.0);
  expectJacobians(*eurocDs(), 1.6);
  expectJacobians(*eurocEucm(), 1.6);
  // On the optical axis the KB projection switches to its limit form; still differentiable.
  Mat23 J;
  const auto kb = tumviKb();
  ASSERT_TRUE(kb->project(Vec3(0, 0, 2), &J));
  EXPECT_NEAR(J(0, 0), 190.97847715128717 / 2, 1e-9);
  EXPECT_NEAR(J(0, 2), 0.0, 1e-12);
}

TEST(CameraModels, InvalidPointsAreReportedNotNaN) {
  const std::vector<std::unique_ptr<CameraModel>> cams = [] {
    std::vector<std::unique_ptr<CameraModel>> v;
    v.push_back(euroc()); v.push_back(tumviKb()); v.push_back(meiIllustrative()); v.push_back(eurocDs()); v.push_back(eurocEucm());
    return v;
  }();
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (const auto& cam : cams) {
    EXPECT_FALSE(cam->project(Vec3(0, 0, 0))) << cam->describe();
    EXPECT_FALSE(cam->project(Vec3(0, 0, -1))) << cam->describe();
    EXPECT_FALSE(cam->project(Vec3(nan, 0, 1))) << cam->describe();
    EXPECT_FALSE(cam->project(Vec3(0, inf, 1))) << cam->describe();
    EXPECT_FALSE(cam->unproject(Vec2(nan, 3))) << cam->describe();
    // Whole sphere and a huge pixel range: whatever is returned is finite.
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int k = 0; k < 5000; ++k) {
      Mat23 J;
      if (auto px = cam->project(Vec3(u(rng), u(rng), u(rng)), &J)) {
        EXPECT_TRUE(px->allFinite());
        EXPECT_TRUE(J.allFinite());
      }
      if (auto b = cam->unproject(Vec2(1e4 * u(rng), 1e4 * u(rng)))) {
        EXPECT_TRUE(b->allFinite());
        EXPECT_NEAR(b->norm(), 1.0, 1e-9);
      }
    }
  }
  // A pinhole camera never accepts a point behind or beside it.
  EXPECT_FALSE(euroc()->project(Vec3(1, 0, 0)));
  EXPECT_FALSE(euroc()->project(Vec3(1, 1, -1e-3)));
  // Double Sphere with alpha > 0.5 has a bounded image circle.
  EXPECT_FALSE(eurocDs()->unproject(Vec2(1e4, 1e4)));
}

TEST(CameraModels, FieldOfViewBeyond180Degrees) {
  // Equidistant fisheye (no distortion) covering 200 degrees: f * theta = radius.
  const auto kb = makeCameraModel(CameraModelType::KannalaBrandt, {200, 200, 400, 400}, {0, 0, 0, 0}, 800, 800);
  const double theta = 100.0 * M_PI / 180.0;  // 10 degrees behind the image plane
  const Vec3 b(std::sin(theta), 0, std::cos(theta));
  const auto px = kb->project(b);
  ASSERT_TRUE(px);
  EXPECT_NEAR(px->x(), 400 + 200 * theta, 1e-9);
  const auto back = kb->unproject(*px);
  ASSERT_TRUE(back);
  EXPECT_LT((*back - b).norm(), 1e-12);
  EXPECT_LT(back->z(), 0.0);

  // MEI with xi = 1.2 sees up to acos(-1/xi) = 146 degrees off-axis.
  const auto mei = meiIllustrative();
  const double t2 = 120.0 * M_PI / 180.0;
  const Vec3 b2(std::sin(t2) * std::cos(0.3), std::sin(t2) * std::sin(0.3), std::cos(t2));
  const auto px2 = mei->project(b2);
  ASSERT_TRUE(px2);
  const auto back2 = mei->unproject(*px2);
  ASSERT_TRUE(back2);
  EXPECT_LT((*back2 - b2).norm(), 1e-9);
  EXPECT_FALSE(mei->project(Vec3(std::sin(2.6), 0, std::cos(2.6))));  // 149 degrees: outside

  // Double Sphere fisheye (xi, alpha typical of a 190-degree lens).
  const auto ds = makeCameraModel(CameraModelType::DoubleSphere, {160, 160, 320, 320, -0.2, 0.6}, {}, 640, 640);
  const double t3 = 95.0 * M_PI / 180.0;
  const Vec3 b3(0, std::sin(t3), std::cos(t3));
  const auto px3 = ds->project(b3);
  ASSERT_TRUE(px3);
  const auto back3 = ds->unproject(*px3);
  ASSERT_TRUE(back3);
  EXPECT_LT((*back3 - b3).norm(), 1e-9);
}

TEST(CameraModels, ValidMaskMarksFisheyeBorder) {
  // A MEI lens (xi > 1) whose image circle is smaller than the 400x400 image: corners are black.
  const auto mei = makeCameraModel(CameraModelType::Mei, {1.2, 100, 100, 200, 200}, {0, 0, 0, 0}, 400, 400);
  const auto mask = mei->validMask();
  ASSERT_EQ(mask.size(), 400u * 400u);
  EXPECT_EQ(mask[200 * 400 + 200], 255);
  EXPECT_EQ(mask[0], 0);  // corner: beyond the mirror's image circle
  // Image circle of MEI with xi>1: radius f / sqrt(xi^2 - 1) = 150.8 px.
  EXPECT_EQ(mask[200 * 400 + 200 + 148], 255);
  EXPECT_EQ(mask[200 * 400 + 200 + 153], 0);
}

TEST(CameraModels, FieldOfViewLimitIsTheLensImageCircle) {
  // An equidistant fisheye behind a 190-degree lens: the model maps rays up to 180 degrees
  // off the axis, the lens only up to 95; f * theta = radius, so the circle's radius is
  // 200 * 95 deg = 331.6 px.
  const auto lens = limitFieldOfView(makeCameraModel(CameraModelType::KannalaBrandt, {200, 200, 400, 400}, {0, 0, 0, 0}, 800, 800), 190);
  EXPECT_DOUBLE_EQ(lens->fieldOfViewDeg(), 190.0);
  EXPECT_EQ(lens->type(), CameraModelType::KannalaBrandt);
  EXPECT_NE(lens->describe().find("fov 190 deg"), std::string::npos) << lens->describe();
  auto ray = [](double deg, double azimuth) {
    const double t = deg * M_PI / 180.0;
    return Vec3(std::sin(t) * std::cos(azimuth), std::sin(t) * std::sin(azimuth), std::cos(t));
  };
  for (double az : {0.0, 1.0, 2.5, 4.0}) {
    // Inside: the model's own mapping, with its Jacobian; outside: no pixel.
    Mat23 J;
    const auto px = lens->project(ray(94.9, az), &J);
    ASSERT_TRUE(px);
    EXPECT_NEAR((*px - Vec2(400, 400)).norm(), 200 * 94.9 * M_PI / 180.0, 1e-9);
    const auto back = lens->unproject(*px);
    ASSERT_TRUE(back);
    EXPECT_LT((*back - ray(94.9, az)).norm(), 1e-12);
    EXPECT_FALSE(lens->project(ray(95.1, az)));
    EXPECT_FALSE(lens->project(3.0 * ray(120, az)));  // any distance
    // A pixel 1 px outside the circle has no ray.
    EXPECT_FALSE(lens->unproject(Vec2(400, 400) + (200 * 95 * M_PI / 180.0 + 1) * Vec2(std::cos(az), std::sin(az))));
  }
  EXPECT_FALSE(lens->project(Vec3(NAN, 0, 1)));
  // The valid mask is the circle: count the pixels within its radius.
  const auto mask = lens->validMask();
  const double r = 200 * 95 * M_PI / 180.0;
  std::size_t inside = 0, marked = 0, wrong = 0;
  for (int y = 0; y < 800; ++y)
    for (int x = 0; x < 800; ++x) {
      const double d = std::hypot(x - 400.0, y - 400.0);
      const bool in = d <= r, on = mask[static_cast<std::size_t>(y) * 800 + x] != 0;
      inside += in, marked += on;
      if (std::abs(d - r) > 0.01 && in != on) ++wrong;
    }
  EXPECT_EQ(wrong, 0u);
  EXPECT_NEAR(static_cast<double>(marked), static_cast<double>(inside), 10.0);
  // A clone keeps the limit; 360 degrees limits nothing; out-of-range fields of view are errors.
  EXPECT_DOUBLE_EQ(lens->clone()->fieldOfViewDeg(), 190.0);
  EXPECT_FALSE(lens->clone()->project(ray(100, 0.3)));
  const auto all = limitFieldOfView(makeCameraModel(CameraModelType::KannalaBrandt, {200, 200, 400, 400}, {0, 0, 0, 0}, 800, 800), 360);
  EXPECT_TRUE(all->project(ray(150, 0.3)));
  EXPECT_THROW(limitFieldOfView(euroc()->clone(), 0), Error);
  EXPECT_THROW(limitFieldOfView(euroc()->clone(), 361), Error);
  EXPECT_THROW(limitFieldOfView(euroc()->clone(), NAN), Error);
}

TEST(CameraModels, FactoryRejectsBadParameters) {
  EXPECT_THROW(makeCameraModel(CameraModelType::PinholeRadtan, {1, 2, 3}, {}, 10, 10), Error);
  EXPECT_THROW(makeCameraModel(CameraModelType::KannalaBrandt, {1, 1, 1, 1}, {0, 0}, 10, 10), Error);
  EXPECT_THROW(makeCameraModel(CameraModelType::PinholeRadtan, {-1, 1, 1, 1}, {}, 10, 10), Error);
  EXPECT_THROW(makeCameraModel(CameraModelType::PinholeRadtan, {1, 1, 1, 1}, {}, 0, 10), Error);
  EXPECT_THROW(makeCameraModel(CameraModelType::DoubleSphere, {1, 1, 1, 1, 0, 1.5}, {}, 10, 10), Error);
  try {
    makeCameraModel(CameraModelType::Mei, {1, 1, 1, 1}, {}, 10, 10);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mei"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("xi fx fy cx cy"), std::string::npos);
  }
  EXPECT_EQ(parseCameraModelType("Pinhole_Equi"), CameraModelType::KannalaBrandt);
  EXPECT_EQ(parseCameraModelType("omni-radtan"), CameraModelType::Mei);
  EXPECT_EQ(parseCameraModelType("ds"), CameraModelType::DoubleSphere);
  EXPECT_FALSE(parseCameraModelType("scaramuzza"));
}
