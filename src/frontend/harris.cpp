#include "mcvio/frontend/harris.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include <algorithm>

#include "mcvio/frontend/kernels.hpp"
#include "simd.hpp"

namespace mcvio::fe {

namespace {
using simd::kLanes;
using simd::Lanes;

// One pass down the image: the Sobel products of each row go into a ring of 2r + 1 rows, and
// each output row's box sums and response are computed while those rows are still in cache;
// a second pass does the non-maximum suppression the same way. Sobel sums are integers and
// their products below 2^21, so the box sums of a 3 x 3 block are exact in float: the order
// of summation cannot change a response (whose expression is harrisResponse's, kernels.hpp,
// as in the CUDA engine).

// The products of one row from the level's float copy (PaddedImage::values; the padded
// border lets the stencil read rows y - 1 and y + 1 and the columns either side). Integer
// Sobel sums are exact in float.
MCVIO_SIMD_CLONES
void gradientProductsRow(const float* r1, int stride, int w, float* xx, float* xy, float* yy) {
  const float* r0 = r1 - stride;
  const float* r2 = r1 + stride;
  using simd::load;
  const Lanes two = simd::splat(2.f);
  int x = 0;
  for (; x + kLanes <= w; x += kLanes) {
    const Lanes a00 = load(r0 + x - 1), a01 = load(r0 + x), a02 = load(r0 + x + 1);
    const Lanes a10 = load(r1 + x - 1), a12 = load(r1 + x + 1);
    const Lanes a20 = load(r2 + x - 1), a21 = load(r2 + x), a22 = load(r2 + x + 1);
    // The Sobel stencil of kernels.hpp's sobel().
    const Lanes gx = (a02 - a00) + two * (a12 - a10) + (a22 - a20);
    const Lanes gy = (a20 - a00) + two * (a21 - a01) + (a22 - a02);
    simd::store(xx + x, gx * gx);
    simd::store(xy + x, gx * gy);
    simd::store(yy + x, gy * gy);
  }
  for (; x < w; ++x) {
    const float gx = (r0[x + 1] - r0[x - 1]) + 2 * (r1[x + 1] - r1[x - 1]) + (r2[x + 1] - r2[x - 1]);
    const float gy = (r2[x - 1] - r0[x - 1]) + 2 * (r2[x] - r0[x]) + (r2[x + 1] - r0[x + 1]);
    xx[x] = gx * gx;
    xy[x] = gx * gy;
    yy[x] = gy * gy;
  }
}

// Column sums of the ring's `n` rows (rows[k] points at row k's three components, each w
// floats apart: xx, xy, yy), then the horizontal box of radius r and the responses of columns
// [b, w - b) into `out`; returns their largest.
MCVIO_SIMD_CLONES
float responseRow(const float* const* rows, int n, int w, int r, int b, float k, float* col, float* out) {
  for (int c = 0; c < 3; ++c) {
    float* dst = col + static_cast<std::size_t>(c) * w;
    const float* first = rows[0] + static_cast<std::size_t>(c) * w;
    for (int x = 0; x < w; ++x) dst[x] = first[x];
    for (int j = 1; j < n; ++j) {
      const float* src = rows[j] + static_cast<std::size_t>(c) * w;
      for (int x = 0; x < w; ++x) dst[x] += src[x];
    }
  }
  const float* cxx = col;
  const float* cxy = col + w;
  const float* cyy = col + 2 * static_cast<std::size_t>(w);
  Lanes best = {};
  float best_tail = 0.f;
  const Lanes kv = simd::splat(k);
  int x = b;
  for (; x + kLanes <= w - b; x += kLanes) {
    Lanes a = simd::load(cxx + x - r), bb = simd::load(cxy + x - r), c = simd::load(cyy + x - r);
    for (int d = -r + 1; d <= r; ++d) a += simd::load(cxx + x + d), bb += simd::load(cxy + x + d), c += simd::load(cyy + x + d);
    const Lanes tr = a + c;
    const Lanes v = (a * c - bb * bb) - kv * tr * tr;
    simd::store(out + x, v);
    best = simd::max(best, v);
  }
  for (; x < w - b; ++x) {
    float a = cxx[x - r], bb = cxy[x - r], c = cyy[x - r];
    for (int d = -r + 1; d <= r; ++d) a += cxx[x + d], bb += cxy[x + d], c += cyy[x + d];
    const float v = harrisResponse(a, bb, c, k);
    out[x] = v;
    best_tail = std::max(best_tail, v);
  }
  for (int i = 0; i < kLanes; ++i) best_tail = std::max(best_tail, best[i]);
  return best_tail;
}

// Max of each column x in [b, w - b) over columns [x - r, x + r] clipped to [b, w - b).
MCVIO_SIMD_CLONES
void rowMax(const float* in, int w, int b, int r, float* out) {
  const int lo = b, hi = w - b;  // the valid columns [lo, hi)
  auto clipped = [&](int x) {
    float m = in[x];
    for (int k = std::max(lo, x - r); k <= std::min(hi - 1, x + r); ++k) m = std::max(m, in[k]);
    out[x] = m;
  };
  int x = lo;
  // Near the edges the window is clipped; in between, whole lanes of unclipped windows.
  for (; x < std::min(hi, lo + r); ++x) clipped(x);
  for (; x + kLanes + r <= hi; x += kLanes) {
    Lanes m = simd::load(in + x - r);
    for (int k = -r + 1; k <= r; ++k) m = simd::max(m, simd::load(in + x + k));
    simd::store(out + x, m);
  }
  for (; x < hi; ++x) clipped(x);
}

// Corners of row y among columns [x0, x1): at least the threshold, equal to their
// neighbourhood's maximum — the column maximum of the `n` row maxima `hrows` (the rows y - nr
// .. y + nr within the valid area), formed here lane by lane rather than stored first —
// inside the mask (may be null). Whole lanes are tested first: most pixels are neither.
MCVIO_SIMD_CLONES
void candidatesInRow(const float* row, const float* const* hrows, int n, const std::uint8_t* mask, int y, int x0, int x1,
                     int nr, float threshold, std::vector<Corner>& out) {
  const Lanes thr = simd::splat(threshold);
  auto consider = [&](int x) {
    const float v = row[x];
    if (v < threshold) return;
    for (int j = 0; j < n; ++j)
      if (v < hrows[j][x]) return;
    if (mask && !mask[x]) return;
    // A plateau would give several maxima; keep the first in scan order.
    if (!out.empty() && out.back().score == v && out.back().y == static_cast<float>(y) && x - static_cast<int>(out.back().x) <= nr)
      return;
    out.push_back({static_cast<float>(x), static_cast<float>(y), v});
  };
  int x = x0;
  for (; x + kLanes <= x1; x += kLanes) {
    Lanes dil = simd::load(hrows[0] + x);
    for (int j = 1; j < n; ++j) dil = simd::max(dil, simd::load(hrows[j] + x));
    const Lanes v = simd::load(row + x);
    if (simd::none(v >= simd::max(thr, dil))) continue;  // one comparison, not two and an and
    for (int i = 0; i < kLanes; ++i) consider(x + i);
  }
  for (; x < x1; ++x) consider(x);
}

}  // namespace

void HarrisDetector::detect(const PaddedImage& img, const std::uint8_t* mask, const HarrisOptions& o, std::vector<Corner>& out) {
  out.clear();
  const int w = img.width, h = img.height;
  const int r = o.block_size / 2, n_rows = 2 * r + 1;
  const int b = std::max(o.border, r + 1);
  const std::size_t n = static_cast<std::size_t>(w) * h, row3 = 3 * static_cast<std::size_t>(w);
  // Buffers keep their size between frames; of the response image only the border outside
  // the valid area needs clearing (the rest is written below).
  response_.resize(n);
  if (w <= 2 * b || h <= 2 * b) {
    std::fill(response_.begin(), response_.end(), 0.f);
    return;
  }
  ring_.resize(row3 * static_cast<std::size_t>(n_rows));
  col_.resize(row3);
  std::fill(response_.begin(), response_.begin() + static_cast<std::ptrdiff_t>(b) * w, 0.f);
  std::fill(response_.end() - static_cast<std::ptrdiff_t>(b) * w, response_.end(), 0.f);
  auto ringRow = [&](int y) { return ring_.data() + row3 * static_cast<std::size_t>(y % n_rows); };
  auto products = [&](int y) {
    float* dst = ringRow(y);
    gradientProductsRow(img.valuesOrigin() + static_cast<std::ptrdiff_t>(y) * img.stride, img.stride, w, dst, dst + w,
                        dst + 2 * static_cast<std::size_t>(w));
  };
  for (int y = b - r; y < b + r; ++y) products(y);
  rows_.resize(static_cast<std::size_t>(n_rows));
  const float** rows = rows_.data();
  float max_response = 0.f;
  for (int y = b; y < h - b; ++y) {
    products(y + r);
    for (int j = 0; j < n_rows; ++j) rows[j] = ringRow(y - r + j);
    float* resp = response_.data() + static_cast<std::size_t>(y) * w;
    std::fill(resp, resp + b, 0.f);
    std::fill(resp + w - b, resp + w, 0.f);
    max_response = std::max(max_response, responseRow(rows, n_rows, w, r, b, o.k, col_.data(), resp));
  }
  if (max_response <= 0.f) return;
  const float threshold = o.quality * max_response;
  // Non-maximum suppression by a separable max filter of radius nms_radius, clipped to the
  // valid area: a corner is a pixel above the threshold equal to the maximum of its
  // (2r+1)^2 neighbourhood. Row maxima go into a ring of 2r + 1 rows.
  const int nr = o.nms_radius, n_max = 2 * nr + 1;
  hmax_.resize(static_cast<std::size_t>(w) * n_max);
  rows_.resize(static_cast<std::size_t>(n_max));
  auto hmaxRow = [&](int y) { return hmax_.data() + static_cast<std::size_t>(w) * (y % n_max); };
  for (int y = b; y < std::min(h - b, b + nr); ++y) rowMax(response_.data() + static_cast<std::size_t>(y) * w, w, b, nr, hmaxRow(y));
  for (int y = b; y < h - b; ++y) {
    if (y + nr < h - b) rowMax(response_.data() + static_cast<std::size_t>(y + nr) * w, w, b, nr, hmaxRow(y + nr));
    const int y0 = std::max(b, y - nr), y1 = std::min(h - b - 1, y + nr);
    for (int yy = y0; yy <= y1; ++yy) rows_[static_cast<std::size_t>(yy - y0)] = hmaxRow(yy);
    candidatesInRow(response_.data() + static_cast<std::size_t>(y) * w, rows_.data(), y1 - y0 + 1,
                    mask ? mask + static_cast<std::size_t>(y) * w : nullptr, y, b, w - b, nr, threshold, out);
  }
}

namespace {
// How far from (x, y) refineCorner reads (the search radius, the block and the Sobel taps),
// and whether that stays inside the image; refineCorners prefetches the same area.
int refineReach(int radius, const HarrisOptions& o) { return radius + o.block_size / 2 + 1; }
bool refinable(int cx, int cy, int width, int height, int reach) {
  return cx >= reach && cy >= reach && cx < width - reach && cy < height - reach;
}
}  // namespace

void refineCorner(const std::uint8_t* image, int width, int height, int stride, int radius, const HarrisOptions& o,
                  float& x, float& y) {
  const int cx = static_cast<int>(std::lround(x)), cy = static_cast<int>(std::lround(y));
  const int h = o.block_size / 2;
  if (!refinable(cx, cy, width, height, refineReach(radius, o))) return;
  // Gradients once over the search area and its block margin (the sums below add them in the
  // order the direct loop did, so the result is the same; 9 Sobel evaluations per position
  // made this a tenth of the tracker's host time).
  const int side = 2 * (radius + h) + 1, x0 = cx - radius - h, y0 = cy - radius - h;
  // The gradient products too, once per pixel: each enters (2h + 1)^2 sums. A product
  // stored and then added is the float the sum formed before (the baseline ISA this is
  // compiled for has no fused multiply-add; with MCVIO_NATIVE the compiler may have fused
  // the old form), so the default build's result is unchanged.
  static thread_local std::vector<float> prod;  // gx gx, gx gy, gy gy; side x side each
  const std::size_t area = static_cast<std::size_t>(side) * side;
  prod.resize(3 * area);
  float* pxx = prod.data();
  float* pxy = pxx + area;
  float* pyy = pxy + area;
  for (int v = 0; v < side; ++v)
    for (int u = 0; u < side; ++u) {
      float gx, gy;
      sobel(image, stride, x0 + u, y0 + v, gx, gy);
      const std::size_t k = static_cast<std::size_t>(v) * side + u;
      pxx[k] = gx * gx, pxy[k] = gx * gy, pyy[k] = gy * gy;
    }
  float best = -std::numeric_limits<float>::infinity();
  int bx = cx, by = cy;
  for (int py = cy - radius; py <= cy + radius; ++py)
    for (int px = cx - radius; px <= cx + radius; ++px) {
      float a = 0, b = 0, c = 0;
      for (int v = -h; v <= h; ++v)
        for (int u = -h; u <= h; ++u) {
          const int k = (py + v - y0) * side + (px + u - x0);
          a += pxx[k];
          b += pxy[k];
          c += pyy[k];
        }
      const float r = harrisResponse(a, b, c, o.k);
      if (r > best) best = r, bx = px, by = py;
    }
  x = static_cast<float>(bx);
  y = static_cast<float>(by);
}

void refineCorners(const std::uint8_t* image, int width, int height, int stride, int radius, const HarrisOptions& o,
                   Corner* corners, std::size_t n) {
  // By the time new corners are placed, the tracker has read the float pyramid since the
  // image's bytes, and each corner's 9 x 9 bytes (radius 2) come from the outer caches: asked
  // for all at once, their loads overlap instead of arriving one area after another
  // (measured in the tracker: ~0.64 -> ~0.56 us a corner, ~22 corners a frame).
  const int reach = refineReach(radius, o);
  for (std::size_t i = 0; i < n; ++i) {
    const int cx = static_cast<int>(std::lround(corners[i].x)), cy = static_cast<int>(std::lround(corners[i].y));
    if (!refinable(cx, cy, width, height, reach)) continue;
    for (int v = -reach; v <= reach; ++v) {
      const std::uint8_t* row = image + static_cast<std::ptrdiff_t>(cy + v) * stride;
      __builtin_prefetch(row + cx - reach);
      __builtin_prefetch(row + cx + reach);
    }
  }
  for (std::size_t i = 0; i < n; ++i) refineCorner(image, width, height, stride, radius, o, corners[i].x, corners[i].y);
}

}  // namespace mcvio::fe
