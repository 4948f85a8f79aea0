#include "mcvio/frontend/harris.hpp"

#include <algorithm>

#include "mcvio/frontend/kernels.hpp"

namespace mcvio::fe {

void HarrisDetector::detect(const PaddedImage& img, const std::uint8_t* mask, const HarrisOptions& o, std::vector<Corner>& out) {
  out.clear();
  const int w = img.width, h = img.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  gxx_.assign(n, 0.f);
  gxy_.assign(n, 0.f);
  gyy_.assign(n, 0.f);
  response_.assign(n, 0.f);
  tmp_.resize(n);
  // Gradient products; the padded border lets the Sobel stencil run on every pixel.
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      float gx, gy;
      sobel(img.origin(), img.stride, x, y, gx, gy);
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      gxx_[i] = gx * gx;
      gxy_[i] = gx * gy;
      gyy_[i] = gy * gy;
    }
  }
  // Box sums over block_size x block_size: horizontal then vertical, for each product.
  const int r = o.block_size / 2;
  auto boxSum = [&](std::vector<float>& a) {
    for (int y = 0; y < h; ++y) {
      const float* row = a.data() + static_cast<std::size_t>(y) * w;
      float* t = tmp_.data() + static_cast<std::size_t>(y) * w;
      for (int x = r; x < w - r; ++x) {
        float s = 0;
        for (int k = -r; k <= r; ++k) s += row[x + k];
        t[x] = s;
      }
    }
    for (int y = r; y < h - r; ++y) {
      float* dst = a.data() + static_cast<std::size_t>(y) * w;
      for (int x = r; x < w - r; ++x) {
        float s = 0;
        for (int k = -r; k <= r; ++k) s += tmp_[static_cast<std::size_t>(y + k) * w + x];
        dst[x] = s;
      }
    }
  };
  boxSum(gxx_);
  boxSum(gxy_);
  boxSum(gyy_);
  const int b = std::max(o.border, r + 1);
  float max_response = 0.f;
  for (int y = b; y < h - b; ++y)
    for (int x = b; x < w - b; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      const float v = harrisResponse(gxx_[i], gxy_[i], gyy_[i], o.k);
      response_[i] = v;
      max_response = std::max(max_response, v);
    }
  if (max_response <= 0.f) return;
  const float threshold = o.quality * max_response;
  const int nr = o.nms_radius;
  for (int y = b; y < h - b; ++y) {
    const float* row = response_.data() + static_cast<std::size_t>(y) * w;
    for (int x = b; x < w - b; ++x) {
      const float v = row[x];
      if (v < threshold) continue;
      if (mask && !mask[static_cast<std::size_t>(y) * w + x]) continue;
      bool is_max = true;
      for (int dy = -nr; dy <= nr && is_max; ++dy) {
        const int yy = y + dy;
        if (yy < b || yy >= h - b) continue;
        const float* rr = response_.data() + static_cast<std::size_t>(yy) * w;
        for (int dx = -nr; dx <= nr; ++dx) {
          const int xx = x + dx;
          if (xx < b || xx >= w - b || (dx == 0 && dy == 0)) continue;
          // Ties go to the first in scan order, so a plateau yields one corner.
          if (rr[xx] > v || (rr[xx] == v && (dy < 0 || (dy == 0 && dx < 0)))) {
            is_max = false;
            break;
          }
        }
      }
      if (is_max) out.push_back({static_cast<float>(x), static_cast<float>(y), v});
    }
  }
}

}  // namespace mcvio::fe
