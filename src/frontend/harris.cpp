#include "mcvio/frontend/harris.hpp"

#include <cmath>
#include <limits>

#include <algorithm>

#include "mcvio/frontend/kernels.hpp"

namespace mcvio::fe {

void HarrisDetector::detect(const PaddedImage& img, const std::uint8_t* mask, const HarrisOptions& o, std::vector<Corner>& out) {
  out.clear();
  const int w = img.width, h = img.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  // Buffers keep their size between frames; nothing here needs them zeroed except the
  // response border, cleared below.
  gxx_.resize(n);
  gxy_.resize(n);
  gyy_.resize(n);
  response_.resize(n);
  tmp_.resize(n);
  // Gradient products; the padded border lets the Sobel stencil run on every pixel.
  for (int y = 0; y < h; ++y) {
    float* pxx = gxx_.data() + static_cast<std::size_t>(y) * w;
    float* pxy = gxy_.data() + static_cast<std::size_t>(y) * w;
    float* pyy = gyy_.data() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      float gx, gy;
      sobel(img.origin(), img.stride, x, y, gx, gy);
      pxx[x] = gx * gx;
      pxy[x] = gx * gy;
      pyy[x] = gy * gy;
    }
  }
  // Box sums over block_size x block_size (horizontal, then vertical) for each product.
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
  std::fill(response_.begin(), response_.end(), 0.f);
  float max_response = 0.f;
  for (int y = b; y < h - b; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * w;
    for (int x = b; x < w - b; ++x) {
      const float v = harrisResponse(gxx_[row + x], gxy_[row + x], gyy_[row + x], o.k);
      response_[row + x] = v;
      max_response = std::max(max_response, v);
    }
  }
  if (max_response <= 0.f) return;
  const float threshold = o.quality * max_response;
  // Non-maximum suppression by a separable max filter of radius nms_radius: a corner is a
  // pixel equal to the maximum of its (2r+1)^2 neighbourhood (gxx_ is reused as scratch).
  const int nr = o.nms_radius;
  std::vector<float>& rowmax = tmp_;
  std::vector<float>& dilated = gxx_;
  for (int y = b; y < h - b; ++y) {
    const float* rr = response_.data() + static_cast<std::size_t>(y) * w;
    float* m = rowmax.data() + static_cast<std::size_t>(y) * w;
    for (int x = b; x < w - b; ++x) {
      float v = rr[x];
      for (int k = std::max(b, x - nr); k <= std::min(w - b - 1, x + nr); ++k) v = std::max(v, rr[k]);
      m[x] = v;
    }
  }
  for (int y = b; y < h - b; ++y) {
    float* d = dilated.data() + static_cast<std::size_t>(y) * w;
    const int y0 = std::max(b, y - nr), y1 = std::min(h - b - 1, y + nr);
    for (int x = b; x < w - b; ++x) d[x] = rowmax[static_cast<std::size_t>(y0) * w + x];
    for (int yy = y0 + 1; yy <= y1; ++yy) {
      const float* m = rowmax.data() + static_cast<std::size_t>(yy) * w;
      for (int x = b; x < w - b; ++x) d[x] = std::max(d[x], m[x]);
    }
  }
  for (int y = b; y < h - b; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * w;
    for (int x = b; x < w - b; ++x) {
      const float v = response_[row + x];
      if (v < threshold || v < dilated[row + x]) continue;
      if (mask && !mask[row + x]) continue;
      // A plateau would give several maxima; keep the first in scan order.
      if (!out.empty() && out.back().score == v && out.back().y == static_cast<float>(y) &&
          x - static_cast<int>(out.back().x) <= nr)
        continue;
      out.push_back({static_cast<float>(x), static_cast<float>(y), v});
    }
  }
}

void refineCorner(const std::uint8_t* image, int width, int height, int stride, int radius, const HarrisOptions& o,
                  float& x, float& y) {
  const int cx = static_cast<int>(std::lround(x)), cy = static_cast<int>(std::lround(y));
  const int h = o.block_size / 2, margin = radius + h + 1;
  if (cx < margin || cy < margin || cx >= width - margin || cy >= height - margin) return;
  float best = -std::numeric_limits<float>::infinity();
  int bx = cx, by = cy;
  for (int py = cy - radius; py <= cy + radius; ++py)
    for (int px = cx - radius; px <= cx + radius; ++px) {
      float a = 0, b = 0, c = 0;
      for (int v = -h; v <= h; ++v)
        for (int u = -h; u <= h; ++u) {
          float gx, gy;
          sobel(image, stride, px + u, py + v, gx, gy);
          a += gx * gx;
          b += gx * gy;
          c += gy * gy;
        }
      const float r = harrisResponse(a, b, c, o.k);
      if (r > best) best = r, bx = px, by = py;
    }
  x = static_cast<float>(bx);
  y = static_cast<float>(by);
}

}  // namespace mcvio::fe
