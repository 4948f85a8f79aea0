#include "mcvio/frontend/image_pyramid.hpp"

#include <algorithm>
#include <cstring>

#include "mcvio/frontend/kernels.hpp"
#include "simd.hpp"

namespace mcvio::fe {

namespace {
MCVIO_SIMD_CLONES
void toFloat(const std::uint8_t* in, std::size_t n, float* out) {
  std::size_t i = 0;
  for (; i + simd::kLanes <= n; i += simd::kLanes) simd::store(out + i, simd::load8(in + i));
  for (; i < n; ++i) out[i] = in[i];
}
}  // namespace

void PaddedImage::resize(int w, int h) {
  if (w == width && h == height) return;
  width = w;
  height = h;
  stride = w + 2 * kPyramidBorder;
  // Slack after the last row: vectorised window loops may read a few pixels past a row end.
  buffer.assign(static_cast<std::size_t>(stride) * (h + 2 * kPyramidBorder) + kBufferSlack, 0);
  values.assign(buffer.size(), 0.f);
}

void PaddedImage::fillBorder() {
  for (int y = 0; y < height; ++y) {
    std::uint8_t* row = origin() + y * stride;
    std::memset(row - kPyramidBorder, row[0], kPyramidBorder);
    std::memset(row + width, row[width - 1], kPyramidBorder);
  }
  const std::uint8_t* first = origin() - kPyramidBorder;
  const std::uint8_t* last = origin() + (height - 1) * stride - kPyramidBorder;
  for (int b = 1; b <= kPyramidBorder; ++b) {
    std::memcpy(const_cast<std::uint8_t*>(first) - b * stride, first, static_cast<std::size_t>(stride));
    std::memcpy(const_cast<std::uint8_t*>(last) + b * stride, last, static_cast<std::size_t>(stride));
  }
}

void PaddedImage::updateValues() { toFloat(buffer.data(), buffer.size(), values.data()); }

void ImagePyramid::build(const ImageU8& image, int levels) {
  levels_.resize(static_cast<std::size_t>(levels) + 1);
  PaddedImage& base = levels_[0];
  base.resize(image.width, image.height);
  for (int y = 0; y < image.height; ++y)
    std::memcpy(base.origin() + y * base.stride, image.row(y), static_cast<std::size_t>(image.width));
  base.fillBorder();
  base.updateValues();
  for (int l = 1; l <= levels; ++l) {
    const PaddedImage& src = levels_[static_cast<std::size_t>(l - 1)];
    PaddedImage& dst = levels_[static_cast<std::size_t>(l)];
    dst.resize((src.width + 1) / 2, (src.height + 1) / 2);
    // Separable 5-tap filter: a vertical pass over the source row band (border included),
    // then a horizontal pass at every other column. The source border supplies neighbours.
    const int span = src.width + 4;
    row_tmp_.resize(static_cast<std::size_t>(span));
    for (int y = 0; y < dst.height; ++y) {
      const std::uint8_t* r[5];
      for (int k = 0; k < 5; ++k) r[k] = src.origin() + std::min(2 * y + k - 2, src.height + 1) * src.stride - 2;
      int* col = row_tmp_.data();
      for (int x = 0; x < span; ++x) col[x] = binomial5(r[0][x], r[1][x], r[2][x], r[3][x], r[4][x]);
      std::uint8_t* out = dst.origin() + y * dst.stride;
      for (int x = 0; x < dst.width; ++x) {
        const int* c = col + 2 * x;  // c[2] is source column 2x
        out[x] = static_cast<std::uint8_t>((binomial5(c[0], c[1], c[2], c[3], c[4]) + 128) >> 8);
      }
    }
    dst.fillBorder();
    dst.updateValues();
  }
}

}  // namespace mcvio::fe
