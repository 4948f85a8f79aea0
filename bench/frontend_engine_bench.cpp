// Front-end engine benchmark on generated images, dependency-free (it runs on the GPU
// machines, which have only a compiler and the CUDA toolkit): for 1, 2 and 4 cameras at
// 752x480 and 1280x1024, per frame set — pyramid, LK of 150 points with the
// forward-backward check, Harris + NMS at level 1, and optionally the anchored refinement of
// every point (21x21 affine + gain, up to 8 iterations) with 15 anchors renewed per frame, as
// the tracker does — it measures the latency from handing over the images to having the
// feature lists on the host (median, p95) and the host CPU time (process CPU clock) per
// frame set, for the cpu engine and, when a device is usable, the cuda engine (with and
// without the pyramid's CUDA graph). Cameras run in their own threads (one CUDA stream each).
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <ctime>
#include <string>
#include <thread>
#include <vector>

#include "../tests/frontend/synthetic_images.hpp"
#include "mcvio/frontend/anchor_refine.hpp"
#include "mcvio/frontend/engine.hpp"
#include "mcvio/frontend/quadtree.hpp"
#include "mcvio/frontend/vector_width.hpp"

using namespace mcvio;
using namespace mcvio::fe;

namespace {

double cpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

struct Result {
  double median_ms, p95_ms, cpu_ms;
};

Result run(const std::string& kind, int cams, int w, int h, int frames, bool anchors) {
  // A few distinct images per camera, shifted a little each frame.
  std::vector<std::vector<ImageU8>> images(static_cast<std::size_t>(cams));
  for (int c = 0; c < cams; ++c)
    for (int f = 0; f < 4; ++f)
      images[static_cast<std::size_t>(c)].push_back(test_images::textured(w, h, 10 + c, 1.5 * f, -0.75 * f));
  std::vector<std::unique_ptr<TrackerEngine>> engines;
  // cuda-nograph: the cuda engine with its pyramid launched kernel by kernel (MCVIO_CUDA_GRAPHS=0
  // as it is made), to measure what the graph saves.
  if (kind == "cuda-nograph") setenv("MCVIO_CUDA_GRAPHS", "0", 1);
  for (int c = 0; c < cams; ++c) engines.push_back(kind == "cpu" ? makeCpuEngine() : makeCudaEngine());
  if (kind == "cuda-nograph") unsetenv("MCVIO_CUDA_GRAPHS");
  std::vector<std::vector<Point2f>> pts(static_cast<std::size_t>(cams));
  std::vector<int> slots;
  AnchorOptions ao;
  ao.window = 21;
  for (int c = 0; c < cams; ++c) {
    auto& e = *engines[static_cast<std::size_t>(c)];
    e.setAnchorOptions(ao);
    e.pushImage(images[static_cast<std::size_t>(c)][0], 3);
    std::vector<Corner> corners;
    e.detect(0, nullptr, HarrisOptions{}, corners);
    for (auto i : quadTreeSelect(corners, 150, w, h)) pts[static_cast<std::size_t>(c)].push_back({corners[i].x, corners[i].y});
    slots.resize(pts[static_cast<std::size_t>(c)].size());
    for (std::size_t k = 0; k < slots.size(); ++k) slots[k] = static_cast<int>(k);
    std::vector<std::uint8_t> valid;
    if (anchors) e.makeAnchors(slots, pts[static_cast<std::size_t>(c)], valid);
  }
  LkOptions lk;
  lk.window = 15;
  std::vector<double> latency;
  double cpu_total = 0;
  for (int f = 0; f < frames + 5; ++f) {
    auto work = [&](int c) {
      auto& e = *engines[static_cast<std::size_t>(c)];
      e.pushImage(images[static_cast<std::size_t>(c)][static_cast<std::size_t>((f + 1) % 4)], 3);
      std::vector<Point2f> est = pts[static_cast<std::size_t>(c)];
      std::vector<LkStatus> st;
      e.track(pts[static_cast<std::size_t>(c)], est, st, lk, 3, 1.0f, 1);
      if (anchors) {
        // Each frame's image is the first one shifted: the anchors of the first image hold.
        const auto& p = pts[static_cast<std::size_t>(c)];
        const int k = (f + 1) % 4;
        std::vector<int> use;
        std::vector<Point2f> q;
        for (std::size_t i = 0; i < p.size(); ++i) use.push_back(static_cast<int>(i)), q.push_back({p[i].x + 1.5f * k, p[i].y - 0.75f * k});
        std::vector<AnchorResult> res;
        std::vector<std::uint8_t> spent, valid;
        e.refineAnchors(use, q, res, spent);
        // 15 renewals, as a tracker has from lost and new tracks (taken from the first
        // image's positions, so that the anchors stay true to it).
        std::vector<int> renew;
        std::vector<Point2f> at;
        for (int i = 0; i < 15 && i < static_cast<int>(p.size()); ++i) {
          const std::size_t j = static_cast<std::size_t>((f * 15 + i) % static_cast<int>(p.size()));
          renew.push_back(static_cast<int>(j)), at.push_back({p[j].x + 1.5f * k, p[j].y - 0.75f * k});
        }
        e.makeAnchors(renew, at, valid);
      }
      std::vector<Corner> corners;
      HarrisOptions ho;
      ho.quality = 1e-4f;
      e.detect(1, nullptr, ho, corners);
    };
    const double c0 = cpuSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> threads;
    for (int c = 1; c < cams; ++c) threads.emplace_back(work, c);
    work(0);
    for (auto& t : threads) t.join();
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (f >= 5) {  // warm-up frames excluded
      latency.push_back(ms);
      cpu_total += (cpuSeconds() - c0) * 1e3;
    }
  }
  return {quantile(latency, 0.5), quantile(latency, 0.95), cpu_total / frames};
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 100;
  std::string why;
  const bool gpu = cudaEngineAvailable(&why);
  if (!gpu) std::printf("cuda engine unavailable: %s (cpu engine only)\n", why.c_str());
  std::printf("engine benchmark: %d frame sets per case after 5 warm-up sets; 150 points, LK 15x15 x 4 levels + FB, Harris at level 1;\n"
              "anchors: + anchored refinement of the 150 points (21x21) and 15 anchors renewed per frame;\n"
              "cpu engine's LK vectors: %d floats (%s); anchored samples by %s\n",
              frames, widestVectorLanes(), vectorLanesReason(), anchorSamplerName());
  std::printf("%-12s %-10s %5s %7s %14s %12s %16s\n", "engine", "resolution", "cams", "anchors", "latency med ms", "p95 ms",
              "host cpu ms/set");
  std::vector<std::pair<std::string, Result>> cuda_vga;  // the cuda engine's 752x480 cases, for #5's verdict
  for (const auto& res : {std::pair{752, 480}, std::pair{1280, 1024}})
    for (int cams : {1, 2, 4})
      for (bool anchors : {false, true})
        for (const std::string kind : {"cpu", "cuda", "cuda-nograph"}) {
          if (kind != "cpu" && !gpu) continue;
          const Result r = run(kind, cams, res.first, res.second, frames, anchors);
          std::printf("%-12s %4dx%-5d %5d %7s %14.3f %12.3f %16.3f\n", kind.c_str(), res.first, res.second, cams, anchors ? "yes" : "no",
                      r.median_ms, r.p95_ms, r.cpu_ms);
          if (kind != "cpu" && res.first == 752) cuda_vga.push_back({kind + std::to_string(cams) + (anchors ? "a" : ""), r});
        }
  // #5's targets, read off the table above (752x480, the cuda engine): the engine's own host
  // time; the tracker's decisions on the host (mcvio bench frontend: host_decisions_ms, ~0.07 ms
  // per frame per camera on this project's CPUs) come on top of it.
  std::printf("\n#5 targets (cuda engine, 752x480):\n");
  if (!gpu) {
    std::printf("  not measured: %s\n", why.c_str());
    return 0;
  }
  auto at = [&](const std::string& key) {
    for (const auto& [k, r] : cuda_vga)
      if (k == key) return r;
    return Result{0, 0, 0};
  };
  auto verdict = [](double v, double limit) { return v <= limit ? "met" : "NOT met"; };
  for (const char* a : {"", "a"}) {
    const Result one = at(std::string("cuda1") + a), four = at(std::string("cuda4") + a);
    const char* with = *a ? "with the anchored refinement" : "without the anchored refinement";
    std::printf("  %s:\n", with);
    std::printf("    latency per frame, 1 camera: median %.3f ms (target <= 0.5: %s)\n", one.median_ms, verdict(one.median_ms, 0.5));
    std::printf("    host CPU per frame per camera: %.3f ms with 1 camera, %.3f with 4 (target <= 0.1: %s)\n", one.cpu_ms,
                four.cpu_ms / 4, verdict(std::max(one.cpu_ms, four.cpu_ms / 4), 0.1));
    std::printf("    4 cameras, one frame set: median %.3f ms (target <= 1: %s)\n", four.median_ms, verdict(four.median_ms, 1.0));
    const Result one_ng = at(std::string("cuda-nograph1") + a);
    std::printf("    the pyramid's graph: host CPU %.3f ms a frame without it, latency %.3f ms (with: %.3f, %.3f)\n", one_ng.cpu_ms,
                one_ng.median_ms, one.cpu_ms, one.median_ms);
  }
  return 0;
}
