#pragma once
// Textured test images generated in code (the GPU machines have no data files): blobs of
// many sizes on smooth waves, rendered through any coordinate map.
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "mcvio/core/image.hpp"

namespace mcvio::test_images {

inline ImageU8 textured(int w, int h, unsigned seed, double shift_x = 0, double shift_y = 0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> acc(static_cast<std::size_t>(w) * h, 128.0);
  // Splat blobs (each touches only its neighbourhood, so this is cheap at any size).
  const int n = w * h / 150;
  for (int i = 0; i < n; ++i) {
    const double cx = u(rng) * w * 1.2 - 0.1 * w + shift_x, cy = u(rng) * h * 1.2 - 0.1 * h + shift_y;
    const double s = 1.5 * std::pow(10.0, u(rng)), a = (u(rng) - 0.5) * 140;
    const int r = static_cast<int>(3 * s) + 1;
    for (int y = std::max(0, static_cast<int>(cy) - r); y <= std::min(h - 1, static_cast<int>(cy) + r); ++y)
      for (int x = std::max(0, static_cast<int>(cx) - r); x <= std::min(w - 1, static_cast<int>(cx) + r); ++x) {
        const double dx = x - cx, dy = y - cy;
        acc[static_cast<std::size_t>(y) * w + x] += a * std::exp(-(dx * dx + dy * dy) / (2 * s * s));
      }
  }
  ImageU8 img(w, h);
  for (std::size_t i = 0; i < acc.size(); ++i) img.pixels[i] = static_cast<std::uint8_t>(std::clamp(acc[i], 0.0, 255.0));
  return img;
}

}  // namespace mcvio::test_images
