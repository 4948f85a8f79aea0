// The CUDA engine against the CPU engine on the same generated images. Skips, saying why,
// where no device is usable.
#include <algorithm>
#include <cmath>
#include <string>

#include "mcvio/frontend/engine.hpp"
#include "mcvio/frontend/quadtree.hpp"
#include "mini_test.hpp"
#include "synthetic_images.hpp"

using namespace mcvio;
using namespace mcvio::fe;

namespace {
bool deviceOrSkip(std::string& why) { return cudaEngineAvailable(&why); }
}  // namespace

TEST_CASE("cuda: Harris corners equal the CPU's") {
  std::string why;
  if (!deviceOrSkip(why)) SKIP(why);
  const ImageU8 img = test_images::textured(752, 480, 3);
  auto cpu = makeCpuEngine();
  auto gpu = makeCudaEngine();
  cpu->pushImage(img, 3);
  gpu->pushImage(img, 3);
  for (int level : {0, 1}) {
    std::vector<Corner> a, b(5, Corner{-7, -7, -7});  // poisoned: must be replaced
    HarrisOptions o;
    cpu->detect(level, nullptr, o, a);
    gpu->detect(level, nullptr, o, b);
    CHECK_MSG(a.size() > 50, "level " << level << ": " << a.size() << " corners");
    // Float sums in another order: responses within 1e-5 relative; the same corners except
    // where two candidates' responses tie to that precision.
    std::size_t same = 0, j = 0;
    for (const auto& c : a) {
      while (j < b.size() && (b[j].y < c.y || (b[j].y == c.y && b[j].x < c.x))) ++j;
      if (j < b.size() && b[j].x == c.x && b[j].y == c.y) {
        ++same;
        CHECK_NEAR(b[j].score, c.score, 1e-5 * std::fabs(c.score) + 1e-3);
      }
    }
    CHECK_MSG(same + 2 >= a.size() && b.size() <= a.size() + 2, "level " << level << ": " << same << " of " << a.size()
                                                                        << " cpu corners found, gpu has " << b.size());
  }
}

TEST_CASE("cuda: LK tracks within 0.05 px of the CPU path, outputs fully written") {
  std::string why;
  if (!deviceOrSkip(why)) SKIP(why);
  const ImageU8 a = test_images::textured(752, 480, 4);
  const ImageU8 b = test_images::textured(752, 480, 4, 3.5, -2.25);
  auto cpu = makeCpuEngine();
  auto gpu = makeCudaEngine();
  for (auto* e : {cpu.get(), gpu.get()}) {
    e->pushImage(a, 3);
    e->pushImage(b, 3);
  }
  // Corners of the first image, found by a third engine that holds only that image.
  std::vector<Corner> corners;
  auto ref = makeCpuEngine();
  ref->pushImage(a, 3);
  ref->detect(0, nullptr, HarrisOptions{}, corners);
  std::vector<Point2f> pts;
  for (auto i : quadTreeSelect(corners, 150, 752, 480)) pts.push_back({corners[i].x, corners[i].y});
  CHECK(pts.size() >= 100);
  std::vector<Point2f> ec = pts, eg = pts;
  std::vector<LkStatus> sc, sg(pts.size(), static_cast<LkStatus>(77));  // poisoned
  LkOptions o;
  o.window = 15;
  cpu->track(pts, ec, sc, o, 3, 1.0f);
  gpu->track(pts, eg, sg, o, 3, 1.0f);
  std::size_t both = 0, agree = 0;
  double worst = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    CHECK(static_cast<int>(sg[i]) <= 3);  // every status written
    agree += sc[i] == sg[i];
    if (sc[i] == LkStatus::Tracked && sg[i] == LkStatus::Tracked) {
      ++both;
      CHECK(std::isfinite(eg[i].x) && std::isfinite(eg[i].y));
      worst = std::max(worst, static_cast<double>(std::hypot(ec[i].x - eg[i].x, ec[i].y - eg[i].y)));
    }
  }
  CHECK_MSG(agree + 2 >= pts.size(), agree << " of " << pts.size() << " statuses agree");
  CHECK_MSG(both + 2 >= pts.size(), both << " tracked by both");
  CHECK_MSG(worst < 0.05, "worst difference " << worst << " px");
}

TEST_CASE("cuda: availability is reported") {
  std::string why;
  const bool ok = cudaEngineAvailable(&why);
  CHECK(ok || !why.empty());
}

MINI_TEST_MAIN
