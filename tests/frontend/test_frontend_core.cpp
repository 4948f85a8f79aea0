// Front-end core against straightforward double-precision references, on textures generated
// here (the GPU machines have no data files).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "mcvio/frontend/anchor_refine.hpp"
#include "mcvio/frontend/engine.hpp"
#include "mcvio/frontend/harris.hpp"
#include "mcvio/frontend/image_pyramid.hpp"
#include "mcvio/frontend/kernels.hpp"
#include "mcvio/frontend/lk.hpp"
#include "mcvio/frontend/quadtree.hpp"
#include "mini_test.hpp"

using namespace mcvio;
using namespace mcvio::fe;

namespace {

// A smooth random texture as a continuous function, so shifted/rotated/scaled images can be
// sampled exactly (no interpolation in the ground truth): sums of random Gaussian blobs and
// sinusoids with wavelengths of 6-60 px; dense enough that every 21x21 window has texture.
struct Texture {
  struct Blob { double x, y, s, a; };
  struct Wave { double kx, ky, ph, a; };
  static constexpr double kCell = 32;
  std::vector<Blob> blobs;
  std::vector<Wave> waves;
  std::vector<std::vector<int>> cells;  // blobs whose 4-sigma disc touches each cell
  int cols = 0, rows = 0;
  double x0 = 0, y0 = 0;
  explicit Texture(unsigned seed, double w = 800, double h = 600) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    // Blob sizes log-uniform over 2-40 px: texture at every pyramid level.
    for (int i = 0; i < 2500; ++i)
      blobs.push_back({u(rng) * w * 1.4 - 0.2 * w, u(rng) * h * 1.4 - 0.2 * h, 2 * std::pow(20.0, u(rng)), (u(rng) - 0.5) * 120});
    for (int i = 0; i < 8; ++i) {
      const double lam = 6 + 54 * u(rng), th = 2 * M_PI * u(rng);
      waves.push_back({2 * M_PI / lam * std::cos(th), 2 * M_PI / lam * std::sin(th), 2 * M_PI * u(rng), 12 * u(rng)});
    }
    // Spatial buckets so that evaluating the texture costs a few blobs, not all of them.
    x0 = -0.2 * w - 200, y0 = -0.2 * h - 200;
    cols = static_cast<int>((1.4 * w + 400) / kCell) + 1, rows = static_cast<int>((1.4 * h + 400) / kCell) + 1;
    cells.resize(static_cast<std::size_t>(cols) * rows);
    for (int i = 0; i < static_cast<int>(blobs.size()); ++i) {
      const auto& b = blobs[static_cast<std::size_t>(i)];
      const double r = 4 * b.s;
      for (int cy = std::max(0, int((b.y - r - y0) / kCell)); cy <= std::min(rows - 1, int((b.y + r - y0) / kCell)); ++cy)
        for (int cx = std::max(0, int((b.x - r - x0) / kCell)); cx <= std::min(cols - 1, int((b.x + r - x0) / kCell)); ++cx)
          cells[static_cast<std::size_t>(cy) * cols + cx].push_back(i);
    }
  }
  double operator()(double x, double y) const {
    double v = 128;
    const int cx = std::clamp(int((x - x0) / kCell), 0, cols - 1), cy = std::clamp(int((y - y0) / kCell), 0, rows - 1);
    for (int i : cells[static_cast<std::size_t>(cy) * cols + cx]) {
      const auto& b = blobs[static_cast<std::size_t>(i)];
      const double dx = x - b.x, dy = y - b.y, r2 = dx * dx + dy * dy;
      if (r2 < 16 * b.s * b.s) v += b.a * std::exp(-r2 / (2 * b.s * b.s)) * (b.s > 10 ? 0.4 : 1.0);
    }
    for (const auto& w : waves) v += w.a * std::sin(w.kx * x + w.ky * y + w.ph);
    return std::clamp(v, 0.0, 255.0);
  }
};

// Renders the texture seen through the map (x, y) -> f(x, y), averaged over 2x2 subsamples.
template <class Map>
ImageU8 render(const Texture& t, int w, int h, Map map) {
  ImageU8 img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double s = 0;
      for (double oy : {-0.25, 0.25})
        for (double ox : {-0.25, 0.25}) {
          double u, v;
          map(x + ox, y + oy, u, v);
          s += t(u, v);
        }
      img.at(x, y) = static_cast<std::uint8_t>(std::lround(s / 4));
    }
  return img;
}

ImageU8 identity(const Texture& t, int w, int h) {
  return render(t, w, h, [](double x, double y, double& u, double& v) { u = x; v = y; });
}

PaddedImage padded(const ImageU8& img) {
  ImagePyramid p;
  p.build(img, 0);
  return p.level(0);
}

// Points to track, chosen as a tracker would: Harris corners spread by the quad-tree, at
// least `margin` px inside the image.
std::vector<Point2f> cornersToTrack(const ImageU8& img, std::size_t n, int margin) {
  HarrisDetector det;
  HarrisOptions o;
  o.border = margin;
  std::vector<Corner> corners;
  det.detect(padded(img), nullptr, o, corners);
  std::vector<Point2f> pts;
  for (auto i : quadTreeSelect(corners, n, img.width, img.height)) pts.push_back({corners[i].x, corners[i].y});
  return pts;
}

}  // namespace

TEST_CASE("pyramid: every level equals the 5-tap binomial of the one below, rounded as integers; borders replicated") {
  const Texture t(1);
  const ImageU8 img = identity(t, 161, 121);  // odd sizes: the last column and row are the border's
  ImagePyramid pyr;
  pyr.build(img, 3);
  CHECK(pyr.levels() == 4);
  CHECK(pyr.level(1).width == 81 && pyr.level(1).height == 61);
  CHECK(pyr.level(3).width == 21 && pyr.level(3).height == 16);
  // Reference: integer sums of the level below with clamped (replicated) edges, (s + 128) >> 8
  // as the CUDA engine's binomial5 computes it. The float path must agree exactly: its sums
  // are integers below 2^16.
  const int k[5] = {1, 4, 6, 4, 1};
  for (int l = 1; l < pyr.levels(); ++l) {
    const PaddedImage& src = pyr.level(l - 1);
    const PaddedImage& dst = pyr.level(l);
    int mismatches = 0;
    for (int y = 0; y < dst.height; ++y)
      for (int x = 0; x < dst.width; ++x) {
        int s = 0;
        for (int j = 0; j < 5; ++j)
          for (int i = 0; i < 5; ++i) {
            const int sx = std::clamp(2 * x + i - 2, 0, src.width - 1), sy = std::clamp(2 * y + j - 2, 0, src.height - 1);
            s += k[i] * k[j] * static_cast<int>(src.at(sx, sy));
          }
        mismatches += dst.at(x, y) != static_cast<float>((s + 128) >> 8);
      }
    CHECK_MSG(mismatches == 0, "level " << l << ": " << mismatches << " pixels differ");
    // Every border pixel is its nearest image pixel.
    int bad_border = 0;
    for (int y = -kPyramidBorder; y < dst.height + kPyramidBorder; ++y)
      for (int x = -kPyramidBorder; x < dst.width + kPyramidBorder; ++x)
        bad_border += dst.at(x, y) != dst.at(std::clamp(x, 0, dst.width - 1), std::clamp(y, 0, dst.height - 1));
    CHECK_MSG(bad_border == 0, "level " << l << ": " << bad_border << " border pixels differ");
  }
  // The base keeps the bytes and their floats, border replicated.
  CHECK(pyr.level(0).at(-5, -5) == img.at(0, 0));
  CHECK(pyr.level(0).at(170, 130) == img.at(160, 120));
  CHECK(pyr.level(0).origin()[-5 * pyr.level(0).stride - 5] == img.at(0, 0));
  CHECK(pyr.level(1).buffer.empty());
  // Without the base's bytes: no bytes anywhere, every float (borders included) the same.
  ImagePyramid floats;
  floats.build(img, 3, false);
  CHECK(floats.level(0).buffer.empty());
  for (int l = 0; l < pyr.levels(); ++l) {
    const PaddedImage& a = pyr.level(l);
    const PaddedImage& b = floats.level(l);
    int differ = 0;
    for (int y = -kPyramidBorder; y < a.height + kPyramidBorder; ++y)
      for (int x = -kPyramidBorder; x < a.width + kPyramidBorder; ++x) differ += a.at(x, y) != b.at(x, y);
    CHECK_MSG(differ == 0, "level " << l << ": " << differ << " floats differ without the base's bytes");
  }
  // Rebuilt with bytes again (the engine's two pyramids swap): the bytes come back.
  floats.build(img, 3, true);
  CHECK(!floats.level(0).buffer.empty() && floats.level(0).origin()[0] == img.at(0, 0));
}

TEST_CASE("harris: responses equal a double-precision reference") {
  const Texture t(2);
  const ImageU8 img = identity(t, 200, 150);
  const PaddedImage pimg = padded(img);
  HarrisDetector det;
  HarrisOptions o;
  std::vector<Corner> corners;
  det.detect(pimg, nullptr, o, corners);
  CHECK(corners.size() > 20);
  // Reference: Sobel with replicated borders, 3x3 box sums, det - k tr^2, all in double.
  auto px = [&](int x, int y) { return static_cast<double>(img.at(std::clamp(x, 0, 199), std::clamp(y, 0, 149))); };
  double worst = 0;
  for (int y = o.border; y < 150 - o.border; ++y)
    for (int x = o.border; x < 200 - o.border; ++x) {
      double a = 0, b = 0, c = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int u = x + dx, v = y + dy;
          const double gx = (px(u + 1, v - 1) - px(u - 1, v - 1)) + 2 * (px(u + 1, v) - px(u - 1, v)) + (px(u + 1, v + 1) - px(u - 1, v + 1));
          const double gy = (px(u - 1, v + 1) - px(u - 1, v - 1)) + 2 * (px(u, v + 1) - px(u, v - 1)) + (px(u + 1, v + 1) - px(u + 1, v - 1));
          a += gx * gx, b += gx * gy, c += gy * gy;
        }
      const double ref = a * c - b * b - 0.04 * (a + c) * (a + c);
      // Float sums are exact here (integers < 2^24); the response's rounding is a few ulp of
      // the largest term, (a + c)^2: allow 1e-6 of it.
      const double err = std::fabs(det.response()[static_cast<std::size_t>(y) * 200 + x] - ref) / std::max(1.0, (a + c) * (a + c));
      worst = std::max(worst, err);
    }
  CHECK_MSG(worst < 1e-6, "worst relative error " << worst);
  // Every reported corner is a local maximum above the threshold.
  float max_r = 0;
  for (float v : det.response()) max_r = std::max(max_r, v);
  for (const auto& c : corners) CHECK(c.score >= o.quality * max_r);
}

TEST_CASE("harris: the mask removes corners") {
  const Texture t(3);
  const ImageU8 img = identity(t, 160, 120);
  std::vector<std::uint8_t> mask(160 * 120, 255);
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 80; ++x) mask[static_cast<std::size_t>(y) * 160 + x] = 0;
  HarrisDetector det;
  std::vector<Corner> corners;
  det.detect(padded(img), mask.data(), HarrisOptions{}, corners);
  CHECK(!corners.empty());
  for (const auto& c : corners) CHECK(c.x >= 80);
}

TEST_CASE("quadtree: best corner per node, spread wider than top-score selection") {
  // Corners clustered in one corner of the image plus a sparse spread elsewhere.
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Corner> corners;
  for (int i = 0; i < 400; ++i) corners.push_back({20 + 100 * u(rng), 20 + 80 * u(rng), 100 + 100 * u(rng)});  // rich texture
  for (int i = 0; i < 120; ++i) corners.push_back({640 * u(rng), 480 * u(rng), 1 + 50 * u(rng)});
  const std::size_t k = 60;
  const auto sel = quadTreeSelect(corners, k, 640, 480);
  CHECK(sel.size() == k);
  // Top-score selection for comparison.
  std::vector<std::size_t> top(corners.size());
  for (std::size_t i = 0; i < top.size(); ++i) top[i] = i;
  std::sort(top.begin(), top.end(), [&](auto a, auto b) { return corners[a].score > corners[b].score; });
  top.resize(k);
  auto occupancy = [&](const std::vector<std::size_t>& idx) {
    bool cell[8][8] = {};
    for (auto i : idx) cell[std::min(7, int(corners[i].y / 60))][std::min(7, int(corners[i].x / 80))] = true;
    int n = 0;
    for (auto& r : cell) for (bool b : r) n += b;
    return n / 64.0;
  };
  CHECK_MSG(occupancy(sel) > 2 * occupancy(top), occupancy(sel) << " vs " << occupancy(top));
  // No two selected corners share a leaf: re-running on the selection alone keeps them all.
  std::vector<Corner> chosen;
  for (auto i : sel) chosen.push_back(corners[i]);
  CHECK(quadTreeSelect(chosen, k, 640, 480).size() == k);
  // With fewer corners than wanted, all are returned, best first.
  std::vector<Corner> few = {{10, 10, 1}, {600, 400, 5}, {300, 200, 3}};
  const auto all = quadTreeSelect(few, 10, 640, 480);
  CHECK(all.size() == 3 && all[0] == 1 && all[1] == 2);
}

namespace {

// Straightforward double-precision LK on one level (template gradients, the window's mean
// brightness difference removed from the residual), as the reference.
bool lkReference(const PaddedImage& I, const PaddedImage& J, double px, double py, double& qx, double& qy, int W,
                 bool remove_offset = true) {
  auto sample = [](const PaddedImage& img, double x, double y) {
    const double fx = std::floor(x), fy = std::floor(y);
    const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
    const double ax = x - fx, ay = y - fy;
    return (1 - ax) * (1 - ay) * img.at(x0, y0) + ax * (1 - ay) * img.at(x0 + 1, y0) + (1 - ax) * ay * img.at(x0, y0 + 1) +
           ax * ay * img.at(x0 + 1, y0 + 1);
  };
  const int h = W / 2;
  // Whether the window of half-size h + `rim` around (x, y), with each sample's bilinear
  // neighbour, stays in img; one pixel more than the samples need (the template's
  // central-difference gradients need one more still).
  auto inside = [h](const PaddedImage& img, double x, double y, int rim) {
    const int r = h + rim;
    return x - r >= 0 && y - r >= 0 && x + r + 1 <= img.width - 1 && y + r + 1 <= img.height - 1;
  };
  if (!inside(I, px, py, 2)) return false;
  double a = 0, b = 0, c = 0;
  std::vector<double> T, GX, GY;
  for (int j = -h; j <= h; ++j)
    for (int i = -h; i <= h; ++i) {
      const double gx = 0.5 * (sample(I, px + i + 1, py + j) - sample(I, px + i - 1, py + j));
      const double gy = 0.5 * (sample(I, px + i, py + j + 1) - sample(I, px + i, py + j - 1));
      T.push_back(sample(I, px + i, py + j));
      GX.push_back(gx);
      GY.push_back(gy);
      a += gx * gx, b += gx * gy, c += gy * gy;
    }
  double mt = 0;
  for (double t : T) mt += t;
  mt /= static_cast<double>(T.size());
  for (int it = 0; it < 100; ++it) {
    if (!inside(J, qx, qy, 1)) return false;  // ran off the image
    std::vector<double> V;
    double mv = 0;
    for (int j = -h; j <= h; ++j)
      for (int i = -h; i <= h; ++i) V.push_back(sample(J, qx + i, qy + j)), mv += V.back();
    mv /= static_cast<double>(V.size());
    if (!remove_offset) mv = mt;
    double ex = 0, ey = 0;
    for (std::size_t k = 0; k < V.size(); ++k) {
      const double e = (V[k] - mv) - (T[k] - mt);
      ex += GX[k] * e, ey += GY[k] * e;
    }
    const double det = a * c - b * b;
    const double dx = (c * ex - b * ey) / det, dy = (a * ey - b * ex) / det;
    qx -= dx, qy -= dy;
    if (dx * dx + dy * dy < 1e-12) return true;
  }
  return true;
}

}  // namespace

TEST_CASE("lk: one level matches the double-precision reference, at every vector width and window") {
  const Texture t(5);
  const ImageU8 a = identity(t, 200, 160);
  const ImageU8 b = render(t, 200, 160, [](double x, double y, double& u, double& v) { u = x + 1.3; v = y - 0.7; });
  const PaddedImage pa = padded(a), pb = padded(b);
  if (widestVectorLanes() == 8) std::printf("  (this CPU has no AVX-512 path: 8 lanes only)\n");
  // 15 px: one 16-lane chunk a row or two 8-lane ones; 21 px: two chunks or three, padded
  // rows of 32 or 24 floats.
  for (int window : {15, 21})
    for (int lanes : {8, 16}) {
      LkTracker lk;
      if (lk.setLanes(lanes) != lanes) continue;
      LkOptions o;
      o.window = window;
      o.epsilon = 1e-4f;
      o.max_iterations = 100;
      double worst = 0;
      int tracked = 0;
      for (int k = 0; k < 40; ++k) {
        const float px = 30 + 3.7f * k, py = 40 + 2.1f * k;
        Point2f q{px, py};
        const auto s = lk.trackLevel(pa, pb, {px, py}, q, o, nullptr);
        if (s != LkStatus::Tracked) continue;
        ++tracked;
        double rx = px, ry = py;
        lkReference(pa, pb, px, py, rx, ry, window);
        worst = std::max(worst, std::hypot(q.x - rx, q.y - ry));
      }
      CHECK_MSG(tracked >= 30, "window " << window << ", " << lanes << " lanes: " << tracked << " of 40 tracked");
      // Same algorithm in float: differences are rounding, far below 0.01 px.
      CHECK_MSG(worst < 0.01, "window " << window << ", " << lanes << " lanes: worst " << worst);
    }
}

TEST_CASE("lk: 8 and 16 lanes track alike, to float rounding") {
  if (widestVectorLanes() == 8) SKIP("this CPU (or build) has no AVX-512 path: 8 lanes only");
  const Texture t(7);
  const ImageU8 a = identity(t, 320, 240);
  const ImageU8 b = render(t, 320, 240, [](double x, double y, double& u, double& v) { u = x - 2.6; v = y + 1.7; });
  ImagePyramid pa, pb;
  pa.build(a, 3);
  pb.build(b, 3);
  const std::vector<Point2f> pts = cornersToTrack(a, 30, 45);
  LkTracker narrow, wide;
  CHECK(narrow.setLanes(8) == 8);
  CHECK(wide.setLanes(16) == 16);
  LkOptions o;
  o.window = 15;
  std::vector<Point2f> e8 = pts, e16 = pts;
  std::vector<LkStatus> s8, s16;
  narrow.track(pa, pb, pts, e8, s8, o, 3);
  wide.track(pa, pb, pts, e16, s16, o, 3);
  double worst = 0;
  int both = 0;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    if (s8[k] != LkStatus::Tracked || s16[k] != LkStatus::Tracked) continue;
    ++both;
    worst = std::max(worst, static_cast<double>(std::hypot(e8[k].x - e16[k].x, e8[k].y - e16[k].y)));
  }
  CHECK(pts.size() >= 20);
  CHECK_MSG(both + 1 >= static_cast<int>(pts.size()), both << " of " << pts.size() << " tracked by both");
  // The sums differ in their order of addition only (relative 1e-6 of sums of ~225 terms); an
  // iteration stops at steps of 0.01 px, so the two may stop one step apart: below 0.01 px.
  CHECK_MSG(worst < 0.01, "worst " << worst);
}

TEST_CASE("lk: recovers sub-pixel shifts to 0.05 px, and a 30 px shift with the pyramid") {
  const Texture t(6);
  const ImageU8 a = identity(t, 320, 240);
  ImagePyramid pa;
  pa.build(a, 3);
  LkTracker lk;
  LkOptions o;
  for (const auto& shift : {std::pair{0.25, -0.4}, std::pair{1.5, 0.75}, std::pair{-3.3, 2.2}, std::pair{30.0, -12.0}}) {
    const ImageU8 b = render(t, 320, 240, [&](double x, double y, double& u, double& v) { u = x - shift.first; v = y - shift.second; });
    ImagePyramid pb;
    pb.build(b, 3);
    const std::vector<Point2f> pts = cornersToTrack(a, 30, 45);
    std::vector<Point2f> est = pts;
    std::vector<LkStatus> st;
    lk.track(pa, pb, pts, est, st, o, 3);
    int ok = 0;
    double worst = 0;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      if (st[k] != LkStatus::Tracked) continue;
      ++ok;
      worst = std::max(worst, std::hypot(est[k].x - (pts[k].x + shift.first), est[k].y - (pts[k].y + shift.second)));
    }
    CHECK(pts.size() >= 20);
    CHECK_MSG(ok + 1 >= static_cast<int>(pts.size()), "shift " << shift.first << "," << shift.second << ": " << ok << " of " << pts.size() << " tracked");
    CHECK_MSG(worst < 0.05, "shift " << shift.first << "," << shift.second << ": worst " << worst);
    // Stopping at level 1 or 2 (the forward-backward check's pass): level-0 pixels, as precise
    // as that level's stop (coarse_epsilon, 0.04 px there) scaled up, with its 2x or 4x coarser
    // resampling: within 0.1 px and 0.25 px. (Level 2 of this 320 x 240 image is 80 x 60 px, a
    // 15-px window a fifth of its width: the 30 px shift takes one point 22 px astray there,
    // which levels 1 and 0 then refuse; so level 2 alone is checked on the smaller shifts.)
    for (int finest : {1, 2}) {
      if (finest == 2 && std::abs(shift.first) > 10) continue;
      std::vector<Point2f> coarse = pts;
      lk.track(pa, pb, pts, coarse, st, o, 3, nullptr, finest);
      double worst_coarse = 0;
      for (std::size_t k = 0; k < pts.size(); ++k)
        if (st[k] == LkStatus::Tracked)
          worst_coarse = std::max(worst_coarse, std::hypot(coarse[k].x - (pts[k].x + shift.first), coarse[k].y - (pts[k].y + shift.second)));
      CHECK_MSG(worst_coarse < (finest == 1 ? 0.1 : 0.25), "shift " << shift.first << " finest level " << finest << ": worst " << worst_coarse);
    }
  }
}

TEST_CASE("lk: a brightness offset does not move the track (exposure)") {
  // The same shifted view twice, once 20 grey brighter (an exposure step). The residual's mean
  // is removed per window, so a constant offset changes nothing but float rounding (and the
  // few pixels clipped at 255): both views track to the same points within 0.01 px. An offset
  // that varies across the window is not removed (a ramp of 0.02 grey per px moved points by
  // up to 0.07 px): zero-mean SSD models an offset, not a gradient.
  // Without the offset removal (the double-precision reference, started at the truth so that
  // only the bias is left) the points move by more than 0.2 px: the test tells the two apart.
  const Texture t(6);
  const ImageU8 a = identity(t, 320, 240);
  ImagePyramid pa;
  pa.build(a, 3);
  const double sx = 1.4, sy = -0.6;
  const ImageU8 b0 = render(t, 320, 240, [&](double x, double y, double& u, double& v) { u = x - sx; v = y - sy; });
  ImageU8 b = b0;
  for (int y = 0; y < b.height; ++y)
    for (int x = 0; x < b.width; ++x)
      b.at(x, y) = static_cast<std::uint8_t>(std::clamp(std::lround(b0.at(x, y) + 20.0), 0L, 255L));
  ImagePyramid pb0, pb;
  pb0.build(b0, 3);
  pb.build(b, 3);
  const std::vector<Point2f> pts = cornersToTrack(a, 30, 45);
  std::vector<Point2f> est0 = pts, est = pts;
  std::vector<LkStatus> st0, st;
  LkTracker lk;
  lk.track(pa, pb0, pts, est0, st0, LkOptions{}, 3);
  lk.track(pa, pb, pts, est, st, LkOptions{}, 3);
  int ok = 0;
  double worst = 0, worst_uncompensated = 0;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    if (st[k] != LkStatus::Tracked || st0[k] != LkStatus::Tracked) continue;
    ++ok;
    worst = std::max(worst, static_cast<double>(std::hypot(est[k].x - est0[k].x, est[k].y - est0[k].y)));
    double rx = pts[k].x + sx, ry = pts[k].y + sy;
    // A reference run off the image counts as moved (the offset's pull did it).
    const bool stayed = lkReference(pa.level(0), pb.level(0), pts[k].x, pts[k].y, rx, ry, 21, false);
    worst_uncompensated = std::max(worst_uncompensated, stayed ? std::hypot(rx - (pts[k].x + sx), ry - (pts[k].y + sy)) : 1e9);
  }
  CHECK(pts.size() >= 20);
  CHECK(ok + 1 >= static_cast<int>(pts.size()));
  CHECK_MSG(worst < 0.01, "worst " << worst);
  CHECK_MSG(worst_uncompensated > 0.2, "uncompensated worst " << worst_uncompensated);
}

TEST_CASE("lk: small rotations and scalings to 0.05 px (with affine refinement)") {
  const Texture t(7);
  const ImageU8 a = identity(t, 320, 240);
  ImagePyramid pa;
  pa.build(a, 3);
  LkTracker lk;
  LkOptions o;
  o.affine_iterations = 10;  // the translation-only model is biased by ~0.1-0.2 px here
  const double cx = 160, cy = 120;
  for (const auto& [angle_deg, scale] : {std::pair{1.0, 1.0}, std::pair{-2.0, 1.0}, std::pair{0.0, 1.02}, std::pair{1.0, 0.98}}) {
    const double th = angle_deg * M_PI / 180, c = std::cos(th), s = std::sin(th);
    // b(x) = a(A^-1 (x - c) + c): a point p of a appears at A (p - c) + c in b.
    const ImageU8 b = render(t, 320, 240, [&](double x, double y, double& u, double& v) {
      const double dx = (x - cx) / scale, dy = (y - cy) / scale;
      u = c * dx + s * dy + cx;
      v = -s * dx + c * dy + cy;
    });
    ImagePyramid pb;
    pb.build(b, 3);
    const std::vector<Point2f> pts = cornersToTrack(a, 30, 30);
    std::vector<Point2f> est = pts;
    std::vector<LkStatus> st;
    lk.track(pa, pb, pts, est, st, o, 3);
    double worst = 0;
    int ok = 0;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      if (st[k] != LkStatus::Tracked) continue;
      ++ok;
      const double dx = pts[k].x - cx, dy = pts[k].y - cy;
      const double ex = scale * (c * dx - s * dy) + cx, ey = scale * (s * dx + c * dy) + cy;
      worst = std::max(worst, std::hypot(est[k].x - ex, est[k].y - ey));
    }
    CHECK(pts.size() >= 20);
    CHECK_MSG(ok + 1 >= static_cast<int>(pts.size()), angle_deg << " deg x" << scale << ": " << ok << " of " << pts.size() << " tracked");
    CHECK_MSG(worst < 0.05, angle_deg << " deg x" << scale << ": worst " << worst);
  }
}

TEST_CASE("lk: a uniform patch is reported, not tracked") {
  ImageU8 flat(100, 100, 90);
  ImagePyramid p;
  p.build(flat, 2);
  LkTracker lk;
  std::vector<Point2f> pts = {{50, 50}}, est = pts;
  std::vector<LkStatus> st;
  lk.track(p, p, pts, est, st, LkOptions{}, 2);
  CHECK(st[0] == LkStatus::LowTexture);
}

TEST_CASE("kernels: solveLk and bilinear weights") {
  float dx = 0, dy = 0;
  CHECK(solveLk(4, 1, 3, 5, 7, 1, 0.1f, dx, dy));
  CHECK_NEAR(4 * dx + 1 * dy, 5, 1e-5);
  CHECK_NEAR(1 * dx + 3 * dy, 7, 1e-5);
  CHECK(!solveLk(1, 1, 1, 1, 1, 1, 0.1f, dx, dy));  // singular
  const BilinearWeights w = bilinearWeights(-0.25f, 2.5f);
  CHECK(w.x0 == -1 && w.y0 == 2);
  CHECK_NEAR(w.w00 + w.w01 + w.w10 + w.w11, 1.0, 1e-6);
  CHECK_NEAR(w.w01, 0.75 * 0.5, 1e-6);
  const BilinearWeights whole = bilinearWeights(-1.0f, 3.0f);  // whole negative coordinates floor to themselves
  CHECK(whole.x0 == -1 && whole.y0 == 3);
  CHECK_NEAR(whole.w00, 1.0, 1e-7);
  // A 0.03 px update stops LK above level 0 (0.04) but not at level 0 (0.01).
  CHECK(lkConverged(0.03f, 0.0f, 1, 0.01f, 0.04f));
  CHECK(!lkConverged(0.03f, 0.0f, 0, 0.01f, 0.04f));
  CHECK(!lkConverged(0.03f, 0.03f, 2, 0.01f, 0.04f));  // |d| = 0.042
}

TEST_CASE("kernels: lkOffsetError equals the zero-mean residual's gradient sums") {
  // The shared kernel forms sum g ((v - m_v) - (t - m_t)) from per-window sums; against the
  // direct double-precision sum on random windows. The float sums of 441 terms round to about
  // 1e-7 of the sum of the terms' magnitudes; the bound allows 1e-5.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> grey(0, 255), grad(-40, 40);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 441;
    std::vector<double> t(n), v(n), gx(n), gy(n);
    for (int k = 0; k < n; ++k) t[k] = grey(rng), v[k] = grey(rng), gx[k] = grad(rng), gy[k] = grad(rng);
    double mt = 0, mv = 0;
    for (int k = 0; k < n; ++k) mt += t[k] / n, mv += v[k] / n;
    LkPhotometry ph;
    double sd = 0, sx = 0, sy = 0, rx = 0, ry = 0, scale = 0;
    for (int k = 0; k < n; ++k) {
      const double tz = t[k] - mt, d = v[k] - mt;
      ph.gx_sum += static_cast<float>(gx[k]), ph.gy_sum += static_cast<float>(gy[k]);
      ph.gx_t += static_cast<float>(gx[k] * tz), ph.gy_t += static_cast<float>(gy[k] * tz);
      sd += d, sx += gx[k] * d, sy += gy[k] * d;
      const double e = (v[k] - mv) - tz;
      rx += gx[k] * e, ry += gy[k] * e, scale += std::abs(gx[k] * e) + std::abs(gy[k] * e);
    }
    float ex, ey, md;
    lkOffsetError(ph, static_cast<float>(n), static_cast<float>(sd), static_cast<float>(sx), static_cast<float>(sy), ex, ey, md);
    CHECK_MSG(std::abs(md - (mv - mt)) < 1e-3, md << " vs " << mv - mt);
    CHECK_MSG(std::abs(ex - rx) < 1e-5 * scale && std::abs(ey - ry) < 1e-5 * scale, ex << "," << ey << " vs " << rx << "," << ry);
  }
}

TEST_CASE("engine: the cpu engine tracks and detects like its parts") {
  const Texture t(9);
  const ImageU8 a = identity(t, 320, 240);
  const ImageU8 b = render(t, 320, 240, [](double x, double y, double& u, double& v) { u = x - 2.25; v = y + 1.5; });
  auto engine = makeCpuEngine();
  CHECK(std::string(engine->name()) == "cpu");
  engine->pushImage(a, 3);
  engine->pushImage(b, 3);
  const std::vector<Point2f> pts = cornersToTrack(a, 30, 40);
  // The forward-backward check on level 1 alone and on levels 1 and 0 (the default): a true
  // shift passes both.
  for (int fb_level : {1, 0}) {
    std::vector<Point2f> est = pts;
    std::vector<LkStatus> st;
    engine->track(pts, est, st, LkOptions{}, 3, 1.0f, fb_level);
    int ok = 0;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      if (st[k] != LkStatus::Tracked) continue;
      ++ok;
      CHECK_NEAR(est[k].x, pts[k].x + 2.25, 0.05);
      CHECK_NEAR(est[k].y, pts[k].y - 1.5, 0.05);
    }
    CHECK_MSG(ok + 1 >= static_cast<int>(pts.size()), "fb_level " << fb_level << ": " << ok << " of " << pts.size());
  }
  // The backward pass's levels: one level (fb_level, at most the top), or 1 and 0.
  CHECK(backFinestLevel(3, 1) == 1 && backTopLevel(3, 1) == 1);
  CHECK(backFinestLevel(3, 0) == 0 && backTopLevel(3, 0) == 1);
  CHECK(backFinestLevel(3, 2) == 2 && backTopLevel(3, 2) == 2);
  CHECK(backFinestLevel(0, 1) == 0 && backTopLevel(0, 1) == 0);  // no pyramid: the base
  CHECK(backFinestLevel(3, 5) == 3 && backTopLevel(3, 5) == 3);
  std::vector<Corner> corners;
  engine->detect(1, nullptr, HarrisOptions{}, corners);
  CHECK(!corners.empty());
  std::string why;
#if !defined(MCVIO_EXPECT_CUDA)
  if (!cudaEngineAvailable(&why)) CHECK(!why.empty());  // the reason is reported
#endif
}

TEST_CASE("harris: a corner found at half resolution is moved back onto the full-resolution corner") {
  // A dark square on a bright background: its top-left corner at (40, 30). Harris peaks at
  // the corner (within the 3x3 Sobel/block support, at most a pixel away).
  ImageU8 img(100, 80, 200);
  for (int y = 30; y < 60; ++y)
    for (int x = 40; x < 75; ++x) img.at(x, y) = 50;
  HarrisOptions o;
  // The peak of the full-resolution response, by brute force.
  float best = -1e30f;
  int bx = 0, by = 0;
  for (int y = 10; y < 70; ++y)
    for (int x = 10; x < 90; ++x) {
      float fx = static_cast<float>(x), fy = static_cast<float>(y);
      refineCorner(img.pixels.data(), 100, 80, 100, 0, o, fx, fy);  // radius 0: stays put
      CHECK(fx == static_cast<float>(x) && fy == static_cast<float>(y));
      float a = 0, b = 0, c = 0;
      for (int v = -1; v <= 1; ++v)
        for (int u = -1; u <= 1; ++u) {
          float gx, gy;
          sobel(img.pixels.data(), 100, x + u, y + v, gx, gy);
          a += gx * gx, b += gx * gy, c += gy * gy;
        }
      if (x < 55 && y < 45 && harrisResponse(a, b, c, o.k) > best) best = harrisResponse(a, b, c, o.k), bx = x, by = y;
    }
  CHECK(std::abs(bx - 40) <= 1 && std::abs(by - 30) <= 1);
  // From every start within 2 px (a level-1 corner scaled to the base level), refinement
  // with radius 2 lands on that peak.
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      float x = static_cast<float>(bx + dx), y = static_cast<float>(by + dy);
      refineCorner(img.pixels.data(), 100, 80, 100, 2, o, x, y);
      CHECK_MSG(x == static_cast<float>(bx) && y == static_cast<float>(by), "from " << dx << "," << dy << " got " << x << "," << y);
    }
  // Too near the border to evaluate: unchanged.
  float x = 2, y = 2;
  refineCorner(img.pixels.data(), 100, 80, 100, 2, o, x, y);
  CHECK(x == 2.0f && y == 2.0f);
  // Many at once (the tracker's call, which asks memory for all their pixels first): each
  // lands where refineCorner puts it, those at the border (any side) stay, scores stay.
  std::vector<Corner> many;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) many.push_back({static_cast<float>(bx + dx), static_cast<float>(by + dy), 1.f + dx});
  for (const auto& edge : {Corner{2, 40, 7}, Corner{97, 40, 7}, Corner{50, 1, 7}, Corner{50, 78, 7}, Corner{0, 0, 7}})
    many.push_back(edge);
  std::vector<Corner> one_by_one = many;
  for (auto& c : one_by_one) refineCorner(img.pixels.data(), 100, 80, 100, 2, o, c.x, c.y);
  refineCorners(img.pixels.data(), 100, 80, 100, 2, o, many.data(), many.size());
  for (std::size_t i = 0; i < many.size(); ++i)
    CHECK_MSG(many[i].x == one_by_one[i].x && many[i].y == one_by_one[i].y && many[i].score == one_by_one[i].score,
              "corner " << i << " got " << many[i].x << "," << many[i].y);
  CHECK(many[25].x == 2.0f && many[29].y == 0.0f);  // the border ones unchanged
  CHECK(many[0].x == static_cast<float>(bx));
}

namespace {
GrayView grayView(const ImageU8& img) { return {img.pixels.data(), img.width, img.height, img.width}; }

// The texture through the similarity x -> s R(th) (x - c) + c + d and an exposure change
// g * I + o: a point p of the identity image appears at s R (p - c) + c + d.
ImageU8 warped(const Texture& t, int w, int h, double th, double s, double dx, double dy, double gain = 1, double offset = 0,
               double cx = 160, double cy = 120) {
  const double c = std::cos(th), sn = std::sin(th);
  ImageU8 img = render(t, w, h, [&](double x, double y, double& u, double& v) {
    const double ax = (x - cx - dx) / s, ay = (y - cy - dy) / s;
    u = c * ax + sn * ay + cx;
    v = -sn * ax + c * ay + cy;
  });
  for (auto& px : img.pixels) px = static_cast<std::uint8_t>(std::clamp(std::lround(gain * px + offset), 0L, 255L));
  return img;
}
Point2f mapped(Point2f p, double th, double s, double dx, double dy, double cx = 160, double cy = 120) {
  const double c = std::cos(th), sn = std::sin(th), x = p.x - cx, y = p.y - cy;
  return {static_cast<float>(s * (c * x - sn * y) + cx + dx), static_cast<float>(s * (sn * x + c * y) + cy + dy)};
}
}  // namespace

TEST_CASE("anchor: recovers a rotated, scaled, re-exposed view to 0.08 px from a 0.8 px error") {
  // 3 degrees, 5 % larger, 15 % darker plus an offset: the affine warp and the gain are part
  // of the model, so what is left is the bilinear resampling of the new image, which blurs
  // the texture's 2-px blobs by an amount that depends on the sub-pixel phase (the template,
  // taken at corner pixels, is not blurred): a few hundredths of a pixel.
  const Texture t(11);
  const ImageU8 a = identity(t, 320, 240);
  const double th = 3 * M_PI / 180, s = 1.05;
  const ImageU8 b = warped(t, 320, 240, th, s, 4.3, -2.6, 0.85, 12);
  // From the identity to a 13 % deformation takes the Gauss-Newton steps ~15-20 iterations;
  // a tracker starts each frame from the previous frame's warp and needs a few.
  AnchorOptions ao;
  ao.max_iterations = 40;
  ao.epsilon = 0.001f;
  AnchorRefiner r(ao);
  const std::vector<Point2f> pts = cornersToTrack(a, 30, 40);
  CHECK_MSG(pts.size() >= 15, pts.size());
  double worst = 0, worst_a = 0;
  int refined = 0;
  for (const auto& p : pts) {
    Anchor an;
    r.makeAnchor(grayView(a), p, an);
    if (!an.valid) continue;
    const Point2f truth = mapped(p, th, s, 4.3, -2.6);
    Point2f q{truth.x + 0.6f, truth.y - 0.5f};
    if (r.refine(grayView(b), an, q) != AnchorResult::Refined) continue;
    ++refined;
    worst = std::max(worst, static_cast<double>(std::hypot(q.x - truth.x, q.y - truth.y)));
    worst_a = std::max({worst_a, std::abs(an.A[0] - s * std::cos(th)), std::abs(an.A[1] + s * std::sin(th)),
                        std::abs(an.A[2] - s * std::sin(th)), std::abs(an.A[3] - s * std::cos(th))});
  }
  CHECK_MSG(refined + 1 >= static_cast<int>(pts.size()), refined << " of " << pts.size() << " refined");
  CHECK_MSG(worst < 0.08, "worst " << worst << " px");
  // Bilinear resampling blurs the new image by a sub-pixel-phase-dependent amount that the
  // template does not have; 0.02 in a warp coefficient moves the window's edge (7 px) 0.14 px.
  CHECK_MSG(worst_a < 0.02, "worst warp coefficient error " << worst_a);
}

TEST_CASE("engine: the cpu engine's anchors, made in one image and refined in the next, recover the view's change") {
  // The engine holds the anchors in the slots the tracker names; the refinement starts 0.7 px
  // off and must land within the 0.08 px the refiner reaches on its own (test above).
  const Texture t(12);
  const ImageU8 a = identity(t, 320, 240);
  const double th = 1 * M_PI / 180, s = 1.02;
  const ImageU8 b = warped(t, 320, 240, th, s, 2.7, -1.4, 0.9, 6);
  auto engine = makeCpuEngine();
  AnchorOptions ao;
  ao.window = 21;
  ao.max_iterations = 30;
  ao.epsilon = 0.001f;
  engine->setAnchorOptions(ao);
  engine->pushImage(a, 3);
  const std::vector<Point2f> pts = cornersToTrack(a, 30, 40);
  std::vector<int> slots;
  for (std::size_t k = 0; k < pts.size(); ++k) slots.push_back(static_cast<int>(2 * k + 1));  // sparse slots
  std::vector<std::uint8_t> valid;
  engine->makeAnchors(slots, pts, valid);
  CHECK(valid.size() == pts.size());
  engine->pushImage(b, 3);
  std::vector<int> used;
  std::vector<Point2f> q, truth;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    if (!valid[k]) continue;
    used.push_back(slots[k]);
    truth.push_back(mapped(pts[k], th, s, 2.7, -1.4));
    q.push_back({truth.back().x - 0.5f, truth.back().y + 0.5f});
  }
  CHECK_MSG(used.size() + 2 >= pts.size(), used.size() << " of " << pts.size() << " anchors valid");
  std::vector<AnchorResult> res(used.size(), static_cast<AnchorResult>(77));  // poisoned: must be written
  std::vector<std::uint8_t> spent;
  engine->refineAnchors(used, q, res, spent);
  int refined = 0;
  double worst = 0;
  for (std::size_t k = 0; k < used.size(); ++k) {
    CHECK(static_cast<int>(res[k]) <= 3);
    if (res[k] != AnchorResult::Refined) continue;
    ++refined;
    CHECK(!spent[k]);  // a 4 % change is far from the 0.5 renewal limit
    worst = std::max(worst, static_cast<double>(std::hypot(q[k].x - truth[k].x, q[k].y - truth[k].y)));
  }
  CHECK_MSG(refined + 1 >= static_cast<int>(used.size()), refined << " of " << used.size() << " refined");
  CHECK_MSG(worst < 0.08, "worst " << worst << " px");
}

TEST_CASE("kernels: the anchored refinement's warp update and photometry equal direct double-precision formulas") {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  // W o W(d)^-1 as 3x3 homogeneous matrices.
  for (int trial = 0; trial < 50; ++trial) {
    AffineWarp w{1 + u(rng), u(rng), u(rng), 1 + u(rng), 100 + 50 * u(rng), 80 + 50 * u(rng)};
    const double d[6] = {u(rng), u(rng), u(rng), u(rng), 5 * u(rng), 5 * u(rng)};
    const double M[3][3] = {{w.a11, w.a12, w.tx}, {w.a21, w.a22, w.ty}, {0, 0, 1}};
    const double D[3][3] = {{1 + d[0], d[1], d[4]}, {d[2], 1 + d[3], d[5]}, {0, 0, 1}};
    // Inverse of D by its adjugate (a 2x2 block and a translation).
    const double det = D[0][0] * D[1][1] - D[0][1] * D[1][0];
    const double Di[3][3] = {{D[1][1] / det, -D[0][1] / det, 0}, {-D[1][0] / det, D[0][0] / det, 0}, {0, 0, 1}};
    double Dinv[3][3] = {{Di[0][0], Di[0][1], -(Di[0][0] * D[0][2] + Di[0][1] * D[1][2])},
                         {Di[1][0], Di[1][1], -(Di[1][0] * D[0][2] + Di[1][1] * D[1][2])},
                         {0, 0, 1}};
    double R[3][3] = {};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < 3; ++k) R[r][c] += M[r][k] * Dinv[k][c];
    CHECK(anchorComposeInverse(d, w));
    CHECK_NEAR(w.a11, R[0][0], 1e-12);
    CHECK_NEAR(w.a12, R[0][1], 1e-12);
    CHECK_NEAR(w.a21, R[1][0], 1e-12);
    CHECK_NEAR(w.a22, R[1][1], 1e-12);
    CHECK_NEAR(w.tx, R[0][2], 1e-9);
    CHECK_NEAR(w.ty, R[1][2], 1e-9);
  }
  const double singular[6] = {-1, 0, 0, -1, 0, 0};
  AffineWarp w0;
  CHECK(!anchorComposeInverse(singular, w0));
  // Photometry on explicit samples: s = 40 + 0.5 (t + 10) for a zero-mean template t (gain 2
  // back to the template, NCC 1), then weights w in (0, 1] and the weighted gain and level.
  std::vector<double> t(200), smp(200), wt(200);
  double mean = 0;
  for (auto& v : t) v = 30 * u(rng), mean += v;
  mean /= static_cast<double>(t.size());
  double tt = 0;
  for (auto& v : t) v -= mean, tt += v * v;
  const double c = 43.0;  // the sums' reference
  double s3[3] = {}, ws[8] = {};
  for (std::size_t k = 0; k < t.size(); ++k) {
    smp[k] = 40 + 0.5 * (t[k] + 10);
    wt[k] = 0.5 + 0.5 * std::abs(std::sin(static_cast<double>(k)));
    const double d = smp[k] - c;
    s3[0] += d, s3[1] += d * d, s3[2] += d * t[k];
    ws[0] += d, ws[1] += d * d, ws[2] += d * t[k], ws[3] += wt[k], ws[4] += wt[k] * d, ws[5] += wt[k] * d * d, ws[6] += wt[k] * t[k],
        ws[7] += wt[k] * t[k] * t[k];
  }
  const double n = static_cast<double>(t.size());
  AnchorPhotometry ph;
  CHECK(anchorStartPhotometry(s3, n, c, static_cast<float>(std::sqrt(tt)), ph));
  CHECK_NEAR(ph.gain, 2.0, 1e-6);
  CHECK_NEAR(ph.level, 45.0, 1e-9);      // the samples' mean: 40 + 0.5 * 10
  CHECK_NEAR(ph.scale, 1e-3, 1e-4);      // NCC 1: the floor sqrt(1e-6)
  double ncc = 0;
  CHECK(anchorUpdatePhotometry(ws, n, c, static_cast<float>(std::sqrt(tt)), ph, ncc));
  CHECK_NEAR(ncc, 1.0, 1e-6);
  CHECK_NEAR(ph.gain, 2.0, 1e-9);        // an exact linear relation survives any weights
  // e = gain (s - level) - t vanishes for every sample.
  for (std::size_t k = 0; k < t.size(); k += 37) CHECK_NEAR(ph.gain * (smp[k] - ph.level) - t[k], 0.0, 1e-9);
  CHECK_NEAR(anchorHuberThreshold(2.0f, AnchorPhotometry{1, 0, 0.25}), 0.5, 1e-7);
  CHECK_NEAR(anchorHuberThreshold(2.0f, AnchorPhotometry{1, 0, 0.0}), 1e-3, 1e-9);  // never zero
  bool spent = false;
  CHECK(anchorAccepted(AffineWarp{1.3, 0.1, 0, 1.2, 10.5, 20}, 10, 20, 0.9, 1.5f, 0.5f, 0.5f, spent));
  CHECK(spent);  // |A - I| = 0.6
  CHECK(!anchorAccepted(AffineWarp{1, 0, 0, 1, 12, 20}, 10, 20, 0.9, 1.5f, 0.5f, 0.5f, spent));   // moved 2 px
  CHECK(!anchorAccepted(AffineWarp{1, 0, 0, 1, 10, 20}, 10, 20, 0.4, 1.5f, 0.5f, 0.5f, spent));   // NCC too low
}

TEST_CASE("anchor: a track's error does not accumulate over 30 frames of biased steps") {
  // Each frame the view turns 0.1 degrees, grows 0.3 % and moves 2 px; the step fed to the
  // refinement carries a 0.1 px bias that a frame-to-frame tracker would add up to 3 px.
  // Against the anchor, every frame must come back to within 0.1 px of the truth (the
  // resampling error of the test above, growing a little with the deformation), 30x less.
  const Texture t(5);
  const ImageU8 a = identity(t, 320, 240);
  AnchorRefiner r;
  const std::vector<Point2f> pts = cornersToTrack(a, 6, 70);
  CHECK(pts.size() >= 4);
  std::vector<Anchor> anchors(pts.size());
  std::vector<Point2f> q = pts;
  for (std::size_t k = 0; k < pts.size(); ++k) r.makeAnchor(grayView(a), pts[k], anchors[k]);
  double worst = 0;
  for (int f = 1; f <= 30; ++f) {
    const double th = 0.1 * f * M_PI / 180, s = std::pow(1.003, f), d = 2.0 * f;
    const ImageU8 b = warped(t, 320, 240, th, s, d, 0.5 * d);
    for (std::size_t k = 0; k < pts.size(); ++k) {
      if (!anchors[k].valid) continue;
      const Point2f before = mapped(pts[k], 0.1 * (f - 1) * M_PI / 180, std::pow(1.003, f - 1), 2.0 * (f - 1), 1.0 * (f - 1));
      const Point2f truth = mapped(pts[k], th, s, d, 0.5 * d);
      q[k] = {q[k].x + (truth.x - before.x) + 0.1f, q[k].y + (truth.y - before.y)};  // biased step
      const auto res = r.refine(grayView(b), anchors[k], q[k]);
      CHECK_MSG(res == AnchorResult::Refined, "frame " << f << " point " << k);
      worst = std::max(worst, static_cast<double>(std::hypot(q[k].x - truth.x, q[k].y - truth.y)));
    }
  }
  CHECK_MSG(worst < 0.1, "worst " << worst << " px");
}

TEST_CASE("anchor: a highlight in the window neither sets the gain nor pulls the point (Huber weights)") {
  // The new view is the old one moved by (2.3, -1.4) px with a 3 x 3 spot 40 grey levels
  // brighter 4-6 px right of and 2-4 px below each point: 9 of the 15-px window's 225 samples.
  // Least squares takes the spot into the gain (it widens the samples' spread) and lets it
  // pull the point with its full residual, ten times the others': 0.38 px off on average over
  // these points. Huber (threshold 2 x the residuals' scale) caps the spot's pull and leaves
  // it out of the gain and offset: 0.10 px. Without the spot both are within the resampling
  // error of the first anchor test (0.08 px).
  const Texture t(21);
  const ImageU8 a = identity(t, 320, 240);
  const std::vector<Point2f> pts = cornersToTrack(a, 20, 40);
  CHECK(pts.size() >= 15);
  const double dx = 2.3, dy = -1.4;
  const ImageU8 moved = render(t, 320, 240, [&](double x, double y, double& u, double& v) {
    u = x - dx;
    v = y - dy;
  });
  AnchorOptions robust, plain;
  plain.huber_scale = 0;
  robust.max_iterations = plain.max_iterations = 30;
  robust.epsilon = plain.epsilon = 0.001f;
  CHECK(robust.huber_scale == 2.0f);
  double sum_robust = 0, sum_plain = 0, worst_clean = 0;
  int compared = 0;
  for (const auto& p : pts) {
    const Point2f truth{static_cast<float>(p.x + dx), static_cast<float>(p.y + dy)};
    ImageU8 spot = moved;
    const int x0 = static_cast<int>(std::ceil(truth.x + 4)), y0 = static_cast<int>(std::ceil(truth.y + 2));
    for (int y = y0; y < y0 + 3; ++y)
      for (int x = x0; x < x0 + 3; ++x) {
        auto& px = spot.pixels[static_cast<std::size_t>(y) * 320 + x];
        px = static_cast<std::uint8_t>(std::min(255, px + 40));
      }
    double err[2] = {};
    bool ok = true;
    for (int k = 0; k < 2; ++k) {
      const AnchorRefiner r(k == 0 ? robust : plain);
      for (const ImageU8* view : {static_cast<const ImageU8*>(&spot), static_cast<const ImageU8*>(&moved)}) {
        Anchor an;
        r.makeAnchor(grayView(a), p, an);
        Point2f q{truth.x + 0.4f, truth.y - 0.3f};
        const bool refined = an.valid && r.refine(grayView(*view), an, q) == AnchorResult::Refined;
        const double e = std::hypot(q.x - truth.x, q.y - truth.y);
        if (view == &spot) {
          ok = ok && refined;
          err[k] = e;
        } else if (refined) {
          worst_clean = std::max(worst_clean, e);
        }
      }
    }
    if (!ok) continue;
    ++compared;
    sum_robust += err[0];
    sum_plain += err[1];
  }
  CHECK_MSG(compared >= 15, compared << " of " << pts.size());
  const double mean_robust = sum_robust / compared, mean_plain = sum_plain / compared;
  CHECK_MSG(mean_robust < 0.15, "Huber: mean " << mean_robust << " px");
  CHECK_MSG(mean_plain > 0.25, "least squares: mean " << mean_plain << " px (the test must tell the two apart)");
  CHECK_MSG(worst_clean < 0.08, "without the spot: worst " << worst_clean << " px");
}

TEST_CASE("anchor: sensor noise alone keeps a faint patch's NCC below 0.8; its refinement is kept and as good as the noise allows") {
  // A faint texture (a sixth of the contrast, around grey 100) with Gaussian noise of 2.5 grey
  // levels (the simulated helmet's), drawn independently into the anchor's image and into
  // the new one, which is the old moved by (1.7, -0.9) px. With signal variance s2 and noise
  // n2 in both images the NCC of a perfect match is about s2 / (s2 + n2): below 0.8 for
  // patches of less than 2 n of contrast, which still carry a usable gradient. The old
  // acceptance (0.8) refused most of these refinements, and a refused one re-anchors the
  // track where the frame-to-frame step left it; 0.5 keeps them. Their error is what the
  // noise dictates: per axis var = 2 n2 / sum g^2 (noise in both patches; g the clean
  // template's gradient), summed over the two axes from the 2x2 normal matrix's inverse.
  // The affine and photometric parameters cost some degrees of freedom, and ~20 points
  // estimate the RMS to about +-20 %: the bound is twice the prediction (measured: 0.38 px
  // against 0.35 predicted, 18 of 25 refused at 0.8). A refused result stays at the 0.64 px
  // start.
  const Texture t(31);
  const double dx = 1.7, dy = -0.9, sigma = 2.5;
  auto faint = [](const ImageU8& img, double noise, unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0, noise);
    ImageU8 out = img;
    for (auto& px : out.pixels) px = static_cast<std::uint8_t>(std::clamp(std::lround(100 + (px - 128) / 6.0 + n(rng)), 0L, 255L));
    return out;
  };
  const ImageU8 base = identity(t, 320, 240);
  const ImageU8 clean = faint(base, 0, 0);
  const ImageU8 a = faint(base, sigma, 1);
  const ImageU8 b = faint(render(t, 320, 240, [&](double x, double y, double& u, double& v) { u = x - dx; v = y - dy; }), sigma, 2);
  const std::vector<Point2f> pts = cornersToTrack(clean, 25, 40);
  CHECK(pts.size() >= 20);
  AnchorOptions kept, strict;
  kept.window = strict.window = 21;  // the tracker's anchor_window
  strict.min_ncc = 0.8f;
  CHECK(kept.min_ncc == 0.5f);
  const AnchorRefiner refiner(kept), strict_refiner(strict);
  int refined = 0, refused_strict = 0;
  double sum_e2 = 0, sum_pred = 0;
  for (const auto& p : pts) {
    const Point2f truth{static_cast<float>(p.x + dx), static_cast<float>(p.y + dy)};
    Anchor an, an_strict;
    refiner.makeAnchor(grayView(a), p, an);
    strict_refiner.makeAnchor(grayView(a), p, an_strict);
    if (!an.valid) continue;
    Point2f q{truth.x + 0.5f, truth.y - 0.4f}, q_strict = q;
    refused_strict += strict_refiner.refine(grayView(b), an_strict, q_strict) == AnchorResult::Rejected;
    if (refiner.refine(grayView(b), an, q) != AnchorResult::Refined) continue;
    ++refined;
    sum_e2 += (q.x - truth.x) * (q.x - truth.x) + (q.y - truth.y) * (q.y - truth.y);
    double gxx = 0, gxy = 0, gyy = 0;
    const int cx = static_cast<int>(std::lround(p.x)), cy = static_cast<int>(std::lround(p.y));
    for (int y = cy - 10; y <= cy + 10; ++y)
      for (int x = cx - 10; x <= cx + 10; ++x) {
        const double gx = 0.5 * (clean.at(x + 1, y) - clean.at(x - 1, y)), gy = 0.5 * (clean.at(x, y + 1) - clean.at(x, y - 1));
        gxx += gx * gx, gxy += gx * gy, gyy += gy * gy;
      }
    sum_pred += 2 * sigma * sigma * (gxx + gyy) / (gxx * gyy - gxy * gxy);
  }
  CHECK_MSG(refined + 1 >= static_cast<int>(pts.size()), refined << " of " << pts.size() << " refined");
  CHECK_MSG(2 * refused_strict >= static_cast<int>(pts.size()), refused_strict << " of " << pts.size() << " refused at NCC 0.8");
  const double rms = std::sqrt(sum_e2 / refined), predicted = std::sqrt(sum_pred / refined);
  CHECK_MSG(rms < 2 * predicted, "error RMS " << rms << " px, predicted " << predicted << " px");
  CHECK_MSG(rms < 0.5, "error RMS " << rms << " px, against 0.64 px at the start");
  std::printf("  faint patches: error RMS %.3f px (predicted %.3f), %d of %zu refused at NCC 0.8\n", rms, predicted, refused_strict,
              pts.size());
}

namespace {
// The bilinear sample of `img` at t + A (x, y), in double precision: the samplers' reference.
double affineBilinear(const ImageU8& img, float tx, float ty, const float A[4], float x, float y) {
  const double u = static_cast<double>(tx) + A[0] * static_cast<double>(x) + A[1] * static_cast<double>(y);
  const double w = static_cast<double>(ty) + A[2] * static_cast<double>(x) + A[3] * static_cast<double>(y);
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(w));
  const double fx = u - x0, fy = w - y0;
  auto at = [&](int i, int j) { return static_cast<double>(img.pixels[static_cast<std::size_t>(j) * img.width + i]); };
  return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) + fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

// The vectorised samplers' arithmetic, one sample at a time: the position by two fused
// multiply-adds, the bilinear blend as three fused lerps (the scalar path writes it as four
// weighted bytes instead, which rounds differently).
float fusedLerpSample(const ImageU8& img, float tx, float ty, const float A[4], float x, float y) {
  const float u = std::fma(A[1], y, std::fma(A[0], x, tx)), v = std::fma(A[3], y, std::fma(A[2], x, ty));
  const float fu = std::floor(u), fv = std::floor(v), wx = u - fu, wy = v - fv;
  const int c = static_cast<int>(fu), r = static_cast<int>(fv);
  auto at = [&](int i, int j) { return static_cast<float>(img.pixels[static_cast<std::size_t>(j) * img.width + i]); };
  const float t = std::fma(wx, at(c + 1, r) - at(c, r), at(c, r));
  const float b = std::fma(wx, at(c + 1, r + 1) - at(c, r + 1), at(c, r + 1));
  return std::fma(wy, b - t, t);
}
}  // namespace

TEST_CASE("anchor: warped samples, vectorised and scalar, equal the double-precision bilinear") {
  // Random bytes (the worst case for rounding: every neighbour differs) under random affine
  // warps, anywhere in the image including its last rows, where the gathers would read past
  // the buffer and the scalar path must take over. A sample is a blend of four bytes with
  // weights summing to 1; what float changes is the position: at ~1e2 px its rounding is
  // ~1e-5 px, times a step of up to 255 grey per pixel, ~3e-3 grey (measured: 1.7e-3).
  std::mt19937 rng(8);
  ImageU8 img(97, 61);
  for (auto& p : img.pixels) p = static_cast<std::uint8_t>(rng() & 0xff);
  const GrayView v = grayView(img);
  const int W = 15, half = W / 2;
  std::vector<float> xs, ys;
  for (int j = 0; j < W; ++j)
    for (int i = 0; i < W; ++i) xs.push_back(static_cast<float>(i - half)), ys.push_back(static_cast<float>(j - half));
  while (xs.size() % 8) xs.push_back(0), ys.push_back(0);
  std::uniform_real_distribution<float> coef(-0.3f, 0.3f);
  double worst = 0;
  int near_bottom = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const float A[4] = {1 + coef(rng), coef(rng), coef(rng), 1 + coef(rng)};
    const float r = half * (std::abs(A[0]) + std::abs(A[1]) + std::abs(A[2]) + std::abs(A[3]));  // a safe margin
    std::uniform_real_distribution<float> px(r + 1, 96 - r - 1), py(r + 1, 60 - r - 1);
    const float tx = px(rng), ty = trial % 4 == 0 ? 60 - r - 1.01f : py(rng);
    near_bottom += trial % 4 == 0;
    std::vector<float> fast(xs.size()), slow(xs.size());
    sampleAffine(v, tx, ty, A, xs.data(), ys.data(), xs.size(), static_cast<float>(half), fast.data(), true);
    sampleAffine(v, tx, ty, A, xs.data(), ys.data(), xs.size(), static_cast<float>(half), slow.data(), false);
    for (std::size_t k = 0; k < xs.size(); ++k) {
      const double exact = affineBilinear(img, tx, ty, A, xs[k], ys[k]);
      worst = std::max({worst, std::abs(fast[k] - exact), std::abs(slow[k] - exact)});
    }
  }
  CHECK(near_bottom == 100);
  CHECK_MSG(worst < 5e-3, "worst " << worst << " grey");
}

TEST_CASE("anchor: a window's vectorised samples are the fused-lerp reference's floats, sheared and stretched rows included") {
  // sampleAffineWindow takes a row's pixels from row loads and byte permutes where the CPU has
  // AVX-512 VBMI, eight samples' pixels from row loads and table lookups on ARM (NEON), and
  // otherwise, and for the rows or groups that span more image rows or columns than those
  // tables hold, gathers them (x86: AVX2 gathers, sampleAffine; ARM: byte by byte). Every one
  // of those paths computes positions and blends with the same fused operations in the same
  // order, so its floats must be fusedLerpSample's exactly, and within the double-precision
  // bilinear's 5e-3 grey (argued above). Windows of 5 to 33 px (5: too narrow for the ARM
  // groups, which leave it to the scalar form; 33: too wide for the permutes), random bytes,
  // warps near the identity (every row within two image rows), sheared (rows across two to
  // six) and stretched (rows wider than 31 columns, groups of eight wider than 15), some at the
  // image's bottom-right corner (loads near the buffer's end, masked stores). sampleAffine's
  // gathers are checked the same way.
  const std::string sampler = anchorSamplerName();
  if (sampler == "scalar") SKIP("no vectorised sampler on this CPU or build (the scalar bilinear only)");
  const bool neon = sampler == "NEON table lookups";
  std::printf("  (%s)\n", sampler.c_str());
  std::mt19937 rng(21);
  ImageU8 img(160, 120);
  for (auto& p : img.pixels) p = static_cast<std::uint8_t>(rng() & 0xff);
  const GrayView v = grayView(img);
  std::uniform_real_distribution<float> unit(-1.f, 1.f);
  int compared = 0, differ = 0, gathered_differ = 0;
  double worst = 0;
  for (int side : {5, 8, 9, 15, 17, 21, 23, 31, 33}) {
    const int half = side / 2;
    std::vector<float> xs, ys;
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) xs.push_back(static_cast<float>(i - half)), ys.push_back(static_cast<float>(j - half));
    while (xs.size() % 16) xs.push_back(0), ys.push_back(0);
    for (int trial = 0; trial < 90; ++trial) {
      float A[4];
      if (trial % 3 == 0) {
        A[0] = 1 + 0.03f * unit(rng), A[1] = 0.03f * unit(rng), A[2] = 0.03f * unit(rng), A[3] = 1 + 0.03f * unit(rng);
      } else if (trial % 3 == 1) {
        const float shear = 0.1f + 0.2f * std::abs(unit(rng));
        A[0] = 1 + 0.3f * unit(rng), A[1] = 0.3f * unit(rng), A[2] = unit(rng) < 0 ? -shear : shear, A[3] = 1 + 0.3f * unit(rng);
      } else {
        A[0] = 2.2f + 0.1f * unit(rng), A[1] = 0.05f * unit(rng), A[2] = 0.03f * unit(rng), A[3] = 1 + 0.1f * unit(rng);
      }
      const float r = half * (std::abs(A[0]) + std::abs(A[1]) + std::abs(A[2]) + std::abs(A[3]));  // a safe margin
      if (2 * r + 4 >= 120) continue;
      std::uniform_real_distribution<float> px(r + 1, 159 - r - 1), py(r + 1, 117 - r - 1);
      const bool corner = trial % 4 == 3;
      const float tx = corner ? 159 - r - 1.01f : px(rng), ty = corner ? 117 - r - 1.01f : py(rng);
      std::vector<float> window(xs.size()), gathered(xs.size());
      sampleAffineWindow(v, tx, ty, A, side, xs.data(), ys.data(), xs.size(), window.data(), true);
      sampleAffine(v, tx, ty, A, xs.data(), ys.data(), xs.size(), static_cast<float>(half), gathered.data(), true);
      // ARM's groups of eight need a window of 8 px at least; a narrower one is sampled in the
      // scalar form.
      const bool vectorised = !neon || side >= 8;
      for (std::size_t k = 0; k < static_cast<std::size_t>(side) * side; ++k) {
        ++compared;
        const float reference = fusedLerpSample(img, tx, ty, A, xs[k], ys[k]);
        differ += vectorised && window[k] != reference;
        gathered_differ += gathered[k] != reference;
        worst = std::max(worst, std::abs(window[k] - affineBilinear(img, tx, ty, A, xs[k], ys[k])));
      }
    }
  }
  CHECK(compared > 100000);
  CHECK_MSG(differ == 0, differ << " of " << compared << " window samples differ from the reference");
  // The flat sampler is vectorised only on x86 (AVX2 gathers); elsewhere it is the scalar form.
  if (!neon)
    CHECK_MSG(gathered_differ == 0, gathered_differ << " of " << compared << " gathered samples differ from the reference");
  CHECK_MSG(worst < 5e-3, "worst " << worst << " grey");
}

TEST_CASE("anchor: refinements at 8 and 16 lanes alike, to float rounding") {
  // The refinement's sums at 16 lanes (AVX-512) add the samples in another order than at 8:
  // the results may differ by float rounding only. Over the synthetic view change of the
  // recovery test the two must agree on every outcome and to 1e-3 px (the iteration stops at
  // 0.01 px steps; rounding moves the sums in the 7th digit).
  if (widestVectorLanes() == 8) SKIP("this CPU (or build) has no AVX-512 path: 8 lanes only");
  const Texture t(5);
  const ImageU8 a = identity(t, 320, 240);
  const double th = 2 * M_PI / 180, sc = 1.03;
  const ImageU8 b = warped(t, 320, 240, th, sc, 1.4, -0.8, 0.9, 6);
  AnchorOptions ao;
  ao.window = 21;
  AnchorRefiner narrow(ao), wide(ao);
  CHECK(narrow.setLanes(8) == 8);
  CHECK(wide.setLanes(16) == 16);
  int refined = 0;
  double worst = 0;
  for (const auto& p : cornersToTrack(a, 30, 40)) {
    Anchor an8, an16;
    narrow.makeAnchor(grayView(a), p, an8);
    wide.makeAnchor(grayView(a), p, an16);
    CHECK(an8.valid == an16.valid);
    if (!an8.valid || !an16.valid) continue;
    const Point2f truth = mapped(p, th, sc, 1.4, -0.8);
    Point2f q8{truth.x + 0.5f, truth.y - 0.4f}, q16 = q8;
    const AnchorResult r8 = narrow.refine(grayView(b), an8, q8), r16 = wide.refine(grayView(b), an16, q16);
    CHECK(r8 == r16);
    if (r8 != AnchorResult::Refined || r16 != AnchorResult::Refined) continue;
    ++refined;
    worst = std::max(worst, static_cast<double>(std::hypot(q8.x - q16.x, q8.y - q16.y)));
  }
  CHECK_MSG(refined >= 20, refined << " refined");
  CHECK_MSG(worst < 1e-3, "worst " << worst << " px apart");
}

TEST_CASE("anchor: another place is not pulled back and mostly refused; a uniform patch and the border are refused") {
  const Texture t(3);
  const ImageU8 a = identity(t, 320, 240);
  AnchorRefiner r;
  const std::vector<Point2f> pts = cornersToTrack(a, 10, 40);
  int refused = 0, tried = 0;
  for (const auto& p : pts) {
    Anchor an;
    r.makeAnchor(grayView(a), p, an);
    if (!an.valid) continue;
    // 9 px away the texture is another: the refinement must not pull the point back (it is
    // more than max_shift_px away), and the NCC test refuses the wrong patch in most cases.
    // Not in all: over 580 such starts on five textures (5-10 px off) 4 % converged within
    // max_shift_px on a patch that passes NCC 0.5 (3 % at 0.8) — the forward-backward check
    // and RANSAC, not this test, are what keep a track on its point.
    Point2f q{p.x + 9, p.y};
    const Point2f before = q;
    ++tried;
    if (r.refine(grayView(a), an, q) != AnchorResult::Refined) {
      ++refused;
      CHECK(q.x == before.x && q.y == before.y);
    } else {
      CHECK_MSG(std::hypot(q.x - before.x, q.y - before.y) <= r.options().max_shift_px, "moved " << q.x - before.x);
    }
  }
  CHECK(tried >= 5);
  CHECK_MSG(10 * refused >= 8 * tried, refused << " of " << tried << " refused");
  const ImageU8 flat(200, 200, 90);
  Anchor an;
  r.makeAnchor(grayView(flat), {100, 100}, an);
  CHECK(!an.valid);
  r.makeAnchor(grayView(a), {5, 100}, an);  // the 15x15 patch would leave the image
  CHECK(!an.valid);
  r.makeAnchor(grayView(a), pts[0], an);
  CHECK(an.valid);
  Point2f q{3, 3};
  CHECK(r.refine(grayView(a), an, q) == AnchorResult::OutOfImage);
}

MINI_TEST_MAIN
