#include "mcvio/frontend/image_pyramid.hpp"

#include <algorithm>
#include <cstring>

#include "mcvio/frontend/kernels.hpp"
#include "simd.hpp"

namespace mcvio::fe {

namespace {
using simd::kLanes;
using simd::Lanes;

MCVIO_SIMD_CLONES
void toFloat(const std::uint8_t* in, std::size_t n, float* out) {
  std::size_t i = 0;
  for (; i + kLanes <= n; i += kLanes) simd::store(out + i, simd::load8(in + i));
  for (; i < n; ++i) out[i] = in[i];
}

// One row of the 2x decimation, on floats. r[k] points at source column -2 of the five
// source rows 2y - 2 .. 2y + 2 (the border supplies the neighbours); col[j] below is the
// vertical sum at source column j - 2. The vertical pass stores its sums de-interleaved
// (even[k] = col[2k], odd[k] = col[2k + 1]) so that the horizontal pass, which needs every
// other column, reads contiguous lanes:
//   out[x] = col[2x] + 4 col[2x+1] + 6 col[2x+2] + 4 col[2x+3] + col[2x+4]
//          = even[x] + 4 odd[x] + 6 even[x+1] + 4 odd[x+1] + even[x+2].
// Sums of integers below 2^16 are exact in float, so the result, (sum + 128) / 256 rounded
// down, equals binomial5's integer one (the CUDA engine's) bit for bit.
MCVIO_SIMD_CLONES
void decimateRow(const float* const* r, int dst_w, float* even, float* odd, float* out) {
  using simd::load;
  const Lanes four = simd::splat(4.f), six = simd::splat(6.f);
  const int pairs = dst_w + 2;  // even[0 .. dst_w + 1], odd[0 .. dst_w]
  for (int k = 0; k < pairs; k += kLanes) {
    const int j = 2 * k;
    Lanes c[2];
    for (int h = 0; h < 2; ++h) {
      const int o = j + h * kLanes;
      c[h] = (load(r[0] + o) + load(r[4] + o)) + four * (load(r[1] + o) + load(r[3] + o)) + six * load(r[2] + o);
    }
    simd::store(even + k, simd::everyOtherLane<0>(c[0], c[1]));
    simd::store(odd + k, simd::everyOtherLane<1>(c[0], c[1]));
  }
  const Lanes half = simd::splat(128.f), scale = simd::splat(1.f / 256.f);
  for (int x = 0; x < dst_w; x += kLanes) {
    const Lanes s = (load(even + x) + load(even + x + 2)) + four * (load(odd + x) + load(odd + x + 1)) + six * load(even + x + 1);
    simd::store(out + x, __builtin_convertvector(__builtin_convertvector((s + half) * scale, simd::Ints8), Lanes));
  }
}
}  // namespace

void PaddedImage::resize(int w, int h, bool with_bytes) {
  if (w == width && h == height && with_bytes == !buffer.empty()) return;
  width = w;
  height = h;
  stride = w + 2 * kPyramidBorder;
  // Slack after the last row: vectorised window loops may read a few pixels past a row end.
  const std::size_t n = static_cast<std::size_t>(stride) * (h + 2 * kPyramidBorder) + kBufferSlack;
  buffer.assign(with_bytes ? n : 0, 0);
  values.assign(n, 0.f);
}

namespace {
// Replicates the outermost pixels of a padded float level into its border.
void replicateBorder(float* origin, int width, int height, int stride) {
  for (int y = 0; y < height; ++y) {
    float* row = origin + static_cast<std::ptrdiff_t>(y) * stride;
    std::fill(row - kPyramidBorder, row, row[0]);
    std::fill(row + width, row + width + kPyramidBorder, row[width - 1]);
  }
  float* first = origin - kPyramidBorder;
  float* last = origin + static_cast<std::ptrdiff_t>(height - 1) * stride - kPyramidBorder;
  for (int b = 1; b <= kPyramidBorder; ++b) {
    std::copy(first, first + stride, first - static_cast<std::ptrdiff_t>(b) * stride);
    std::copy(last, last + stride, last + static_cast<std::ptrdiff_t>(b) * stride);
  }
}
}  // namespace

void ImagePyramid::build(const ImageU8& image, int levels, bool base_bytes) {
  levels_.resize(static_cast<std::size_t>(levels) + 1);
  PaddedImage& base = levels_[0];
  base.resize(image.width, image.height, base_bytes);
  const int w = image.width, s = base.stride;
  if (base_bytes) {
    // Row by row, while the row is in cache: the bytes, their left and right border, their
    // floats; then the top and bottom border rows, copied in both layouts.
    for (int y = 0; y < image.height; ++y) {
      std::uint8_t* row = base.origin() + static_cast<std::ptrdiff_t>(y) * s;
      std::memcpy(row, image.row(y), static_cast<std::size_t>(w));
      std::memset(row - kPyramidBorder, row[0], kPyramidBorder);
      std::memset(row + w, row[w - 1], kPyramidBorder);
      toFloat(row - kPyramidBorder, static_cast<std::size_t>(s), base.valuesOrigin() + static_cast<std::ptrdiff_t>(y) * s - kPyramidBorder);
    }
  } else {
    // Floats only, straight from the image's rows, the border replicated after.
    for (int y = 0; y < image.height; ++y) {
      float* row = base.valuesOrigin() + static_cast<std::ptrdiff_t>(y) * s;
      toFloat(image.row(y), static_cast<std::size_t>(w), row);
      std::fill(row - kPyramidBorder, row, row[0]);
      std::fill(row + w, row + w + kPyramidBorder, row[w - 1]);
    }
  }
  for (int b = 1; b <= kPyramidBorder; ++b) {
    const std::ptrdiff_t top = -kPyramidBorder - static_cast<std::ptrdiff_t>(b) * s, first = -kPyramidBorder;
    const std::ptrdiff_t bottom = static_cast<std::ptrdiff_t>(image.height - 1 + b) * s - kPyramidBorder;
    const std::ptrdiff_t last = static_cast<std::ptrdiff_t>(image.height - 1) * s - kPyramidBorder;
    if (base_bytes) {
      std::memcpy(base.origin() + top, base.origin() + first, static_cast<std::size_t>(s));
      std::memcpy(base.origin() + bottom, base.origin() + last, static_cast<std::size_t>(s));
    }
    std::memcpy(base.valuesOrigin() + top, base.valuesOrigin() + first, sizeof(float) * s);
    std::memcpy(base.valuesOrigin() + bottom, base.valuesOrigin() + last, sizeof(float) * s);
  }
  for (int l = 1; l <= levels; ++l) {
    const PaddedImage& src = levels_[static_cast<std::size_t>(l - 1)];
    PaddedImage& dst = levels_[static_cast<std::size_t>(l)];
    dst.resize((src.width + 1) / 2, (src.height + 1) / 2, false);
    // The vertical pass reads up to two lanes of pairs past the last one it needs (still in
    // the source's border or the next row), and the scratch rows take whole lanes.
    const std::size_t pairs = static_cast<std::size_t>(dst.width) + 2 + 2 * kLanes;
    even_.resize(pairs);
    odd_.resize(pairs);
    const float* r[5];
    for (int y = 0; y < dst.height; ++y) {
      for (int k = 0; k < 5; ++k)
        r[k] = src.valuesOrigin() + static_cast<std::ptrdiff_t>(std::min(2 * y + k - 2, src.height + 1)) * src.stride - 2;
      decimateRow(r, dst.width, even_.data(), odd_.data(), dst.valuesOrigin() + static_cast<std::ptrdiff_t>(y) * dst.stride);
    }
    // The horizontal pass wrote whole lanes, past the row's end into its border: replicate after.
    replicateBorder(dst.valuesOrigin(), dst.width, dst.height, dst.stride);
  }
}

}  // namespace mcvio::fe
