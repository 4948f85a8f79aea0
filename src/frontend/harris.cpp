#include "mcvio/frontend/harris.hpp"

#include <cmath>
#include <limits>

#include <algorithm>

#include "mcvio/frontend/kernels.hpp"
#include "simd.hpp"

namespace mcvio::fe {

namespace {
using simd::kLanes;
using simd::Lanes;

// The image-wide passes, written as plain loops over a row that the compiler vectorises
// (and compiles for AVX2 as well, see simd.hpp). Sobel sums are integers and their products
// below 2^21, so every box sum of up to 7x7 of them is exact in float: the order of
// summation cannot change a response.

MCVIO_SIMD_CLONES
void gradientProducts(const std::uint8_t* img, int stride, int w, int h, float* xx, float* xy, float* yy) {
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* r0 = img + (y - 1) * stride;
    const std::uint8_t* r1 = r0 + stride;
    const std::uint8_t* r2 = r1 + stride;
    float* pxx = xx + static_cast<std::size_t>(y) * w;
    float* pxy = xy + static_cast<std::size_t>(y) * w;
    float* pyy = yy + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      // The Sobel stencil of kernels.hpp's sobel(), unrolled over the row.
      const int gxi = (r0[x + 1] - r0[x - 1]) + 2 * (r1[x + 1] - r1[x - 1]) + (r2[x + 1] - r2[x - 1]);
      const int gyi = (r2[x - 1] - r0[x - 1]) + 2 * (r2[x] - r0[x]) + (r2[x + 1] - r0[x + 1]);
      const float gx = static_cast<float>(gxi), gy = static_cast<float>(gyi);
      pxx[x] = gx * gx;
      pxy[x] = gx * gy;
      pyy[x] = gy * gy;
    }
  }
}

// Box sum of radius r over rows [r, h - r) and columns [r, w - r), in place (tmp: scratch).
MCVIO_SIMD_CLONES
void boxSum(float* a, float* tmp, int w, int h, int r) {
  for (int y = r; y < h - r; ++y) {
    float* t = tmp + static_cast<std::size_t>(y) * w;
    const float* src = a + static_cast<std::size_t>(y - r) * w;
    for (int x = 0; x < w; ++x) t[x] = src[x];
    for (int k = 1; k <= 2 * r; ++k) {
      const float* row = src + static_cast<std::size_t>(k) * w;
      for (int x = 0; x < w; ++x) t[x] += row[x];
    }
  }
  for (int y = r; y < h - r; ++y) {
    const float* t = tmp + static_cast<std::size_t>(y) * w;
    float* dst = a + static_cast<std::size_t>(y) * w;
    for (int x = r; x < w - r; ++x) dst[x] = t[x - r];
    for (int k = -r + 1; k <= r; ++k)
      for (int x = r; x < w - r; ++x) dst[x] += t[x + k];
  }
}

// Responses in rows and columns [b, size - b), zero elsewhere; returns the largest.
MCVIO_SIMD_CLONES
float responses(const float* xx, const float* xy, const float* yy, float* out, int w, int h, int b, float k) {
  Lanes best = {};
  float best_tail = 0.f;
  for (int y = b; y < h - b; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * w;
    int x = b;
    for (; x + kLanes <= w - b; x += kLanes) {
      const Lanes a = simd::load(xx + row + x), c = simd::load(yy + row + x), bb = simd::load(xy + row + x);
      const Lanes tr = a + c;
      const Lanes v = (a * c - bb * bb) - k * tr * tr;
      simd::store(out + row + x, v);
      best = simd::max(best, v);
    }
    for (; x < w - b; ++x) {
      const float v = harrisResponse(xx[row + x], xy[row + x], yy[row + x], k);
      out[row + x] = v;
      best_tail = std::max(best_tail, v);
    }
  }
  for (int i = 0; i < kLanes; ++i) best_tail = std::max(best_tail, best[i]);
  return best_tail;
}

// Max over a (2r+1)^2 neighbourhood clipped to [b, size - b) (tmp: scratch).
MCVIO_SIMD_CLONES
void maxFilter(const float* in, float* tmp, float* out, int w, int h, int b, int r) {
  for (int y = b; y < h - b; ++y) {
    const float* src = in + static_cast<std::size_t>(y) * w;
    float* m = tmp + static_cast<std::size_t>(y) * w;
    for (int x = b; x < w - b; ++x) m[x] = src[x];
    for (int k = 1; k <= r; ++k) {
      // Neighbours k to the right and k to the left, where they are inside the valid area.
      for (int x = b; x < w - b - k; ++x) m[x] = std::max(m[x], src[x + k]);
      for (int x = b + k; x < w - b; ++x) m[x] = std::max(m[x], src[x - k]);
    }
  }
  for (int y = b; y < h - b; ++y) {
    float* d = out + static_cast<std::size_t>(y) * w;
    const int y0 = std::max(b, y - r), y1 = std::min(h - b - 1, y + r);
    const float* first = tmp + static_cast<std::size_t>(y0) * w;
    for (int x = b; x < w - b; ++x) d[x] = first[x];
    for (int yy = y0 + 1; yy <= y1; ++yy) {
      const float* m = tmp + static_cast<std::size_t>(yy) * w;
      for (int x = b; x < w - b; ++x) d[x] = std::max(d[x], m[x]);
    }
  }
}

}  // namespace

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
  gradientProducts(img.origin(), img.stride, w, h, gxx_.data(), gxy_.data(), gyy_.data());
  const int r = o.block_size / 2;
  boxSum(gxx_.data(), tmp_.data(), w, h, r);
  boxSum(gxy_.data(), tmp_.data(), w, h, r);
  boxSum(gyy_.data(), tmp_.data(), w, h, r);
  const int b = std::max(o.border, r + 1);
  std::fill(response_.begin(), response_.end(), 0.f);
  const float max_response = responses(gxx_.data(), gxy_.data(), gyy_.data(), response_.data(), w, h, b, o.k);
  if (max_response <= 0.f) return;
  const float threshold = o.quality * max_response;
  // Non-maximum suppression by a separable max filter of radius nms_radius: a corner is a
  // pixel equal to the maximum of its (2r+1)^2 neighbourhood (gxx_ is reused as scratch).
  const int nr = o.nms_radius;
  float* dilated = gxx_.data();
  maxFilter(response_.data(), tmp_.data(), dilated, w, h, b, nr);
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
