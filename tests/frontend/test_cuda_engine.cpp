// The CUDA engine against the CPU engine on the same generated images. Skips, saying why,
// where no device is usable. Built a second time with MCVIO_CUDA_EMULATED against the same
// engine source run by the CPU emulator, which is always usable: there the kernels run in
// every CI build, and the emulator's counts check what crosses the bus.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <initializer_list>
#include <memory>
#include <string>

#include "mcvio/frontend/engine.hpp"
#include "mcvio/frontend/quadtree.hpp"
#include "mini_test.hpp"
#include "synthetic_images.hpp"
#if defined(MCVIO_CUDA_EMULATED)
#include "emulated_engine.hpp"
#endif

using namespace mcvio;
using namespace mcvio::fe;

namespace {
#if defined(MCVIO_CUDA_EMULATED)
bool deviceOrSkip(std::string& why) {
  return emulatedCudaEngineAvailable(&why);
}
std::unique_ptr<TrackerEngine> makeGpuEngine() {
  return makeEmulatedCudaEngine();
}
#else
bool deviceOrSkip(std::string& why) {
  return cudaEngineAvailable(&why);
}
std::unique_ptr<TrackerEngine> makeGpuEngine() {
  return makeCudaEngine();
}
#endif

// A generated image, the same image shifted, and a CPU and a CUDA engine.
struct EnginePair {
  ImageU8 a, b;
  std::unique_ptr<TrackerEngine> cpu, gpu;
};
EnginePair enginePair(unsigned seed, double shift_x, double shift_y) {
  return {test_images::textured(752, 480, seed), test_images::textured(752, 480, seed, shift_x, shift_y),
          makeCpuEngine(), makeGpuEngine()};
}

// 150 Harris corners of `img` spread by the quad-tree, found by an engine of its own.
std::vector<Point2f> cornersOf(const ImageU8& img) {
  auto ref = makeCpuEngine();
  ref->pushImage(img, 3);
  std::vector<Corner> corners;
  ref->detect(0, nullptr, HarrisOptions{}, corners);
  std::vector<Point2f> pts;
  for (auto i : quadTreeSelect(corners, 150, img.width, img.height)) pts.push_back({corners[i].x, corners[i].y});
  return pts;
}
}  // namespace

#if defined(MCVIO_CUDA_EMULATED)
TEST_CASE("cuda (emulated): the first engine asks for blocking waits; where the device was active already it works on") {
  // The host must wait for the GPU without spinning a core: the first engine asks for
  // blocking synchronisation before it makes the device's context. Where some other code
  // made it first (MCVIO_CUDA_EMULATOR_ACTIVE=1, as ctest runs this binary a third time) the
  // runtime refuses the flags; the engine must then work on, with no stale error left for
  // its first launch check to report.
  const bool active = std::getenv("MCVIO_CUDA_EMULATOR_ACTIVE") != nullptr;
  auto gpu = makeGpuEngine();
  if (active)
    CHECK(cuemu::deviceFlags() == 0);
  else
    CHECK(cuemu::deviceFlags() & cuemu::kScheduleBlockingSync);
  const ImageU8 img = test_images::textured(752, 480, 3);
  gpu->pushImage(img, 3);  // checks the runtime's last error after its launches
  std::vector<Corner> corners;
  gpu->detect(1, nullptr, HarrisOptions{}, corners);
  CHECK(corners.size() > 50);
}
#endif

TEST_CASE("cuda: Harris corners equal the CPU's") {
  std::string why;
  if (!deviceOrSkip(why)) SKIP(why);
  const ImageU8 img = test_images::textured(752, 480, 3);
  auto cpu = makeCpuEngine();
  auto gpu = makeGpuEngine();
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
    CHECK_MSG(same + 2 >= a.size() && b.size() <= a.size() + 2,
              "level " << level << ": " << same << " of " << a.size() << " cpu corners found, gpu has " << b.size());
  }
}

TEST_CASE("cuda: LK tracks within 0.05 px of the CPU path, outputs fully written") {
  std::string why;
  if (!deviceOrSkip(why)) SKIP(why);
  auto [a, b, cpu, gpu] = enginePair(4, 3.5, -2.25);
  for (auto* e : {cpu.get(), gpu.get()}) {
    e->pushImage(a, 3);
    e->pushImage(b, 3);
  }
  const std::vector<Point2f> pts = cornersOf(a);
  CHECK(pts.size() >= 100);
  std::vector<Point2f> ec = pts, eg = pts;
  std::vector<LkStatus> sc, sg(pts.size(), static_cast<LkStatus>(77));  // poisoned
  LkOptions o;
  o.window = 15;
  cpu->track(pts, ec, sc, o, 3, 1.0f, 1);
  gpu->track(pts, eg, sg, o, 3, 1.0f, 1);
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

TEST_CASE("cuda: anchored refinement within 0.05 px of the CPU engine, outputs fully written") {
  std::string why;
  if (!deviceOrSkip(why)) SKIP(why);
  auto [a, b, cpu, gpu] = enginePair(6, 1.3, -0.6);
  AnchorOptions ao;
  ao.window = 21;
  const std::vector<Point2f> pts = cornersOf(a);
  cpu->pushImage(a, 3);
  std::vector<int> slots;
  for (std::size_t k = 0; k < pts.size(); ++k) slots.push_back(static_cast<int>(pts.size() - 1 - k));  // any order
  std::vector<std::uint8_t> vc, vg(pts.size(), 77);
  cpu->setAnchorOptions(ao);
  gpu->setAnchorOptions(ao);
  gpu->pushImage(a, 3);
  cpu->makeAnchors(slots, pts, vc);
  gpu->makeAnchors(slots, pts, vg);
  std::size_t valid_agree = 0;
  std::vector<int> used;
  std::vector<Point2f> start;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    CHECK(vg[k] <= 1);
    valid_agree += vc[k] == vg[k];
    if (vc[k] && vg[k]) used.push_back(slots[k]), start.push_back({pts[k].x + 1.3f + 0.4f, pts[k].y - 0.6f - 0.3f});
  }
  CHECK_MSG(valid_agree + 2 >= pts.size(), valid_agree << " of " << pts.size() << " validities agree");
  CHECK(used.size() >= 100);
  cpu->pushImage(b, 3);
  gpu->pushImage(b, 3);
  std::vector<Point2f> qc = start, qg = start;
  std::vector<AnchorResult> rc, rg(used.size(), static_cast<AnchorResult>(77));
  std::vector<std::uint8_t> sc, sg(used.size(), 77);
  cpu->refineAnchors(used, qc, rc, sc);
  gpu->refineAnchors(used, qg, rg, sg);
  std::size_t agree = 0, both = 0;
  double worst = 0, worst_truth = 0;
  for (std::size_t k = 0; k < used.size(); ++k) {
    CHECK(static_cast<int>(rg[k]) <= 3 && sg[k] <= 1);  // every result written
    agree += rc[k] == rg[k];
    if (rc[k] != AnchorResult::Refined || rg[k] != AnchorResult::Refined) continue;
    ++both;
    worst = std::max(worst, static_cast<double>(std::hypot(qc[k].x - qg[k].x, qc[k].y - qg[k].y)));
    const float tx = start[k].x - 0.4f, ty = start[k].y + 0.3f;
    worst_truth = std::max(worst_truth, static_cast<double>(std::hypot(qg[k].x - tx, qg[k].y - ty)));
  }
  CHECK_MSG(agree + 2 >= used.size(), agree << " of " << used.size() << " results agree");
  CHECK_MSG(both + 5 >= used.size(), both << " refined by both");
  CHECK_MSG(worst < 0.05, "worst difference " << worst << " px");
  CHECK_MSG(worst_truth < 0.1, "worst error " << worst_truth << " px");
}

TEST_CASE("cuda: an engine per camera, images pushed back to back without a call between") {
  // Each camera has its own engine (its own stream); the second is made after the first has
  // created the context. Nothing obliges a caller to make a synchronising call between two
  // images, so the next image's upload may reuse the staging buffer while the last is in
  // flight: the tracks must still come from the last two images pushed.
  std::string why;
  if (!deviceOrSkip(why)) SKIP(why);
  auto [a, b, cpu, gpu] = enginePair(8, -2.5, 1.75);
  auto gpu2 = makeGpuEngine();
  const ImageU8 other = test_images::textured(752, 480, 99);
  cpu->pushImage(a, 3);
  cpu->pushImage(b, 3);
  for (auto* e : {gpu.get(), gpu2.get()})
    for (const ImageU8* img : std::initializer_list<const ImageU8*>{&other, &a, &other, &a, &b}) e->pushImage(*img, 3);
  const std::vector<Point2f> pts = cornersOf(a);
  LkOptions o;
  o.window = 15;
  std::vector<Point2f> ec = pts;
  std::vector<LkStatus> sc;
  cpu->track(pts, ec, sc, o, 3, 1.0f, 1);
  for (auto* e : {gpu.get(), gpu2.get()}) {
    std::vector<Point2f> eg = pts;
    std::vector<LkStatus> sg;
    e->track(pts, eg, sg, o, 3, 1.0f, 1);
    std::size_t both = 0;
    double worst = 0;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (sc[i] == LkStatus::Tracked && sg[i] == LkStatus::Tracked) {
        ++both;
        worst = std::max(worst, static_cast<double>(std::hypot(ec[i].x - eg[i].x, ec[i].y - eg[i].y)));
      }
    CHECK_MSG(both + 2 >= pts.size(), both << " of " << pts.size() << " tracked by both");
    CHECK_MSG(worst < 0.05, "worst difference " << worst << " px");
  }
}

#if defined(MCVIO_CUDA_EMULATED)
namespace {
// One engine through three frames (anchors made on the first): the third frame's outputs and
// what it cost, counted by the emulator.
struct SteadyFrame {
  cuemu::Stats stats;
  std::size_t held_before = 0, image_bytes = 0, points = 0;
  std::vector<Point2f> tracked;
  std::vector<LkStatus> status;
  std::vector<Corner> corners;
  std::vector<AnchorResult> results;
};
SteadyFrame steadyFrame() {
  const ImageU8 a = test_images::textured(752, 480, 11), b = test_images::textured(752, 480, 11, 1.5, -0.5),
                c = test_images::textured(752, 480, 11, 3.0, -1.0);
  const std::vector<Point2f> pts = cornersOf(a);
  std::vector<int> slots(pts.size());
  for (std::size_t k = 0; k < slots.size(); ++k) slots[k] = static_cast<int>(k);
  auto gpu = makeGpuEngine();
  AnchorOptions ao;
  ao.window = 21;
  gpu->setAnchorOptions(ao);
  LkOptions o;
  o.window = 15;
  SteadyFrame r;
  std::vector<std::uint8_t> valid, spent;
  std::vector<Point2f> cur = pts;
  auto frame = [&](const ImageU8& img) {
    gpu->pushImage(img, 3);
    std::vector<Point2f> est = cur;
    gpu->track(cur, est, r.status, o, 3, 1.0f, 0);
    gpu->detect(1, nullptr, HarrisOptions{}, r.corners);
    gpu->refineAnchors(slots, est, r.results, spent);  // from the LK results, as the tracker does
    cur = est;
  };
  gpu->pushImage(a, 3);
  gpu->makeAnchors(slots, pts, valid);
  frame(b);  // the first frame allocates (and captures) what the next ones reuse
  r.held_before = cuemu::stats().device_bytes_allocated;
  cuemu::resetStats();
  frame(c);
  r.stats = cuemu::stats();
  r.tracked = cur;
  r.image_bytes = a.pixels.size();
  r.points = pts.size();
  return r;
}

bool sameBits(const SteadyFrame& x, const SteadyFrame& y) {
  auto same = [](const auto& u, const auto& v) {
    return u.size() == v.size() && std::memcmp(u.data(), v.data(), u.size() * sizeof(u[0])) == 0;
  };
  return same(x.tracked, y.tracked) && same(x.status, y.status) && same(x.corners, y.corners) && same(x.results, y.results);
}
}  // namespace

TEST_CASE(
    "cuda (emulated): a frame sends up its image and points, brings back lists only, pinned, in buffers it already "
    "has, in 16 runtime calls") {
  // #5's "data stays on the GPU": the previous pyramid is kept, the image goes up from pinned
  // memory, only feature lists come back, and a frame in the steady state allocates nothing.
  const SteadyFrame f = steadyFrame();
  const cuemu::Stats& s = f.stats;
  const std::size_t image = f.image_bytes, n = f.points;
  CHECK_MSG(s.bytes_to_device >= image && s.bytes_to_device <= image + 64 * n,
            s.bytes_to_device << " bytes up for a " << image << "-byte image and " << n << " points");
  // Back: per point its pixel and status (LK), pixel, result and flag (refinement); the
  // counters and the corners, with room for twice the last count and 256 more.
  CHECK_MSG(s.bytes_to_host <= 20 * n + sizeof(Corner) * (2 * f.corners.size() + 256) + 64 && s.bytes_to_host < image / 10,
            s.bytes_to_host << " bytes back for " << n << " points and " << f.corners.size() << " corners");
  // The runtime calls a frame costs the host (#5's 0.1 ms): the pyramid as one graph (its
  // upload and 4 kernels, one a level), launches for LK with its backward check and final
  // tests (1), Harris (2) and the anchored refinement (1); one copy each way per call, the
  // corners' count with the corners; one wait per call that returns results, and the staging
  // buffer's event.
  CHECK_MSG(s.graph_launches == 1 && s.graph_nodes == 5, s.graph_launches << " graph launches of " << s.graph_nodes << " nodes");
  CHECK_MSG(s.launches == 4, s.launches << " launches");
  CHECK_MSG(s.copies <= 5 && s.waits <= 4 && s.memsets <= 1 && s.events <= 1,
            s.copies << " copies, " << s.waits << " waits, " << s.memsets << " memsets, " << s.events << " events");
  CHECK_MSG(s.pageable_async_copies == 0, s.pageable_async_copies << " asynchronous copies from pageable memory");
  CHECK_MSG(s.device_bytes_allocated == f.held_before,
            "device memory " << f.held_before << " -> " << s.device_bytes_allocated << " bytes");
  CHECK(s.bytes_device_to_device == 0);
  CHECK(f.corners.size() > 50);
  CHECK(std::count(f.results.begin(), f.results.end(), AnchorResult::Refined) > static_cast<long>(n / 2));
}

TEST_CASE("cuda (emulated): without graphs, asked for or where the runtime cannot capture, the same bits in 20 calls") {
  const SteadyFrame with = steadyFrame();
  // The engine's switch, and the emulator's refusal to capture (the engine falls back).
  for (const auto& [env, value] : {std::pair{"MCVIO_CUDA_GRAPHS", "0"}, std::pair{"MCVIO_CUDA_EMULATOR_NO_GRAPHS", "1"}}) {
    setenv(env, value, 1);
    const SteadyFrame without = steadyFrame();
    unsetenv(env);
    CHECK_MSG(sameBits(with, without), env);
    CHECK_MSG(without.stats.graph_launches == 0 && without.stats.launches == 8,
              env << ": " << without.stats.graph_launches << " graph launches, " << without.stats.launches << " launches");
    CHECK_MSG(without.stats.copies <= 6, env << ": " << without.stats.copies << " copies");
  }
}
#endif

TEST_CASE("cuda: availability is reported") {
  std::string why;
  const bool ok = deviceOrSkip(why);
  CHECK(ok || !why.empty());
}

MINI_TEST_MAIN
