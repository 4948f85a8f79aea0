#include "mcvio/sim/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace mcvio::sim {

CameraRenderer::CameraRenderer(const CameraModel& cam) : width_(cam.width()), height_(cam.height()) {
  const std::size_t n = static_cast<std::size_t>(width_) * height_;
  bearing_.assign(n, Vec3::Zero());
  pixel_angle_.assign(n, 0.f);
  vignette_.assign(n, 0.f);
  // Rays through pixel centres; the pixel's angular size from its neighbours' rays.
  for (int y = 0; y < height_; ++y)
    for (int x = 0; x < width_; ++x)
      if (auto b = cam.unproject(Vec2(x, y))) bearing_[static_cast<std::size_t>(y) * width_ + x] = *b;
  for (int y = 0; y < height_; ++y)
    for (int x = 0; x < width_; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
      const Vec3& b = bearing_[i];
      if (b.isZero()) continue;
      const Vec3& bx = bearing_[static_cast<std::size_t>(y) * width_ + (x + 1 < width_ ? x + 1 : x - 1)];
      const Vec3& by = bearing_[static_cast<std::size_t>(y + 1 < height_ ? y + 1 : y - 1) * width_ + x];
      double a = 0;
      int k = 0;
      if (!bx.isZero()) a += std::acos(std::clamp(b.dot(bx), -1.0, 1.0)), ++k;
      if (!by.isZero()) a += std::acos(std::clamp(b.dot(by), -1.0, 1.0)), ++k;
      pixel_angle_[i] = static_cast<float>(k ? a / k : 1e-3);
      // cos^4 falloff with the angle from the axis (clamped at 90 degrees for fisheyes).
      const double c = std::max(b.z(), 0.0);
      vignette_[i] = static_cast<float>(1.0 - c * c * c * c);  // brightness loss before scaling
    }
}

void CameraRenderer::render(const Scene& scene, const std::vector<Pose>& T_world_cam, double gain, const RenderOptions& o,
                            std::uint64_t noise_seed, ImageU8& image, std::vector<std::uint16_t>* range_mm) const {
  // Buffers are reused between calls: on these VMs the first touch of a fresh page costs
  // ~12 us, which would add milliseconds per image.
  const std::size_t npix = static_cast<std::size_t>(width_) * height_;
  if (image.width != width_ || image.height != height_) image = ImageU8(width_, height_);
  std::fill(image.pixels.begin(), image.pixels.end(), 0);
  if (range_mm) range_mm->assign(npix, 0);
  // Sensor noise: a table of Gaussian samples indexed by a fast generator; drawing
  // through std::normal_distribution per pixel cost more than the texture lookups.
  static const std::vector<float> kGauss = [] {
    std::vector<float> g(1 << 16);
    std::mt19937_64 r(12345);
    std::normal_distribution<float> n(0.f, 1.f);
    for (auto& x : g) x = n(r);
    return g;
  }();
  std::uint64_t state = noise_seed | 1;
  auto next = [&state] {  // xorshift64*
    state ^= state >> 12;
    state ^= state << 25;
    state ^= state >> 27;
    return state * 2685821657736338717ULL;
  };
  const float noise_std = static_cast<float>(o.noise_std);
  const float inv_samples = 1.0f / static_cast<float>(T_world_cam.size());
  std::vector<Mat3> R;
  for (const auto& T : T_world_cam) R.push_back(T.R());
  // Ray casting on a coarse grid first (every kCell pixels): where the four grid rays around
  // a pixel hit the same quad, the pixel's ray is tested against that quad alone, and only
  // pixels near silhouettes walk the BVH. A surface smaller than kCell pixels that falls
  // between grid rays can be missed; at 4 px that is far below what a tracker could use.
  constexpr int kCell = 4;
  const int gw = (width_ + kCell - 1) / kCell + 1, gh = (height_ + kCell - 1) / kCell + 1;
  thread_local std::vector<int> grid;
  grid.resize(static_cast<std::size_t>(gw) * gh);
  auto gridQuad = [&](std::size_t s, int gx, int gy, int& hint) {
    const int x = std::min(gx * kCell, width_ - 1), y = std::min(gy * kCell, height_ - 1);
    const Vec3& b = bearing_[static_cast<std::size_t>(y) * width_ + x];
    if (b.isZero()) return -2;  // no ray
    const auto hit = scene.intersect(T_world_cam[s].p(), R[s] * b, hint);
    if (!hit) return -1;
    hint = hit->quad;
    return hit->quad;
  };
  thread_local std::vector<float> value;
  value.assign(npix, 0.f);
  for (std::size_t s = 0; s < T_world_cam.size(); ++s) {
    int hint = -1;
    for (int gy = 0; gy < gh; ++gy)
      for (int gx = 0; gx < gw; ++gx) grid[static_cast<std::size_t>(gy) * gw + gx] = gridQuad(s, gx, gy, hint);
    for (int y = 0; y < height_; ++y) {
      const int gy = y / kCell;
      for (int x = 0; x < width_; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
        const Vec3& b = bearing_[i];
        if (b.isZero()) continue;  // outside the model: black, like a fisheye's border
        const int gx = x / kCell;
        const int q00 = grid[static_cast<std::size_t>(gy) * gw + gx], q10 = grid[static_cast<std::size_t>(gy) * gw + gx + 1];
        const int q01 = grid[static_cast<std::size_t>(gy + 1) * gw + gx], q11 = grid[static_cast<std::size_t>(gy + 1) * gw + gx + 1];
        const Vec3 d = R[s] * b;
        std::optional<Hit> hit;
        const bool same = q00 == q10 && q00 == q01 && q00 == q11;
        if (same && q00 == -1) {
          value[i] += o.sky;
          continue;
        }
        if (same && q00 >= 0) hit = scene.intersectQuad(q00, T_world_cam[s].p(), d);
        if (!hit) {
          hit = scene.intersect(T_world_cam[s].p(), d, q00 >= 0 ? q00 : hint);
          if (!hit) {
            value[i] += o.sky;
            continue;
          }
        }
        const Vec3& n = scene.quads()[hit->quad].normal;
        // Footprint of the pixel on the surface: grows with distance and with obliquity
        // (geometric mean of the two axes of the footprint ellipse). Float is plenty here.
        const float cos_inc = std::max(static_cast<float>(std::abs(n.dot(d))), 0.05f);
        const double footprint = static_cast<float>(hit->t) * pixel_angle_[i] / std::sqrt(cos_inc);
        value[i] += scene.shade(*hit, footprint);
        if (s == 0 && range_mm) (*range_mm)[i] = static_cast<std::uint16_t>(std::clamp(hit->t * 1000.0 + 0.5, 1.0, 65535.0));
      }
    }
  }
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
      if (bearing_[i].isZero()) continue;
      float val = value[i];
      val *= inv_samples;
      const float vig = 1.0f - static_cast<float>(o.vignetting) * vignette_[i];
      float v = 255.f * val * vig * static_cast<float>(gain);
      if (noise_std > 0) v += noise_std * kGauss[next() >> 48];
      image.pixels[i] = static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.f, 255.f));
    }
  }
}

}  // namespace mcvio::sim
