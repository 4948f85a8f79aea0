#pragma once
// Gaussian image pyramid (5-tap binomial, 2x decimation as OpenCV's pyrDown) whose level
// buffers are allocated once and reused frame after frame. Each level keeps a border of
// `kPyramidBorder` replicated pixels so that window samples near the edge need no checks.
#include <cstdint>
#include <vector>

#include "mcvio/core/image.hpp"

namespace mcvio::fe {

constexpr int kPyramidBorder = 16;
/// Bytes after the last row, so SIMD loops may read up to this far past a row end.
constexpr int kBufferSlack = 32;

/// One level: width x height pixels as floats (`values`) padded by kPyramidBorder on every
/// side, which LK's window loops and Harris read: widening bytes to floats in every iteration
/// cost more than the arithmetic (GCC 12 has no single-instruction byte-to-float path for
/// vector types), once per frame it costs little. The base level also keeps its bytes in the
/// same layout (`buffer`), which the anchored refinement's gathers and the affine LK read;
/// the levels above are computed from the floats and have no bytes (`buffer` empty).
struct PaddedImage {
  int width = 0, height = 0, stride = 0;
  std::vector<std::uint8_t> buffer;
  std::vector<float> values;
  const std::uint8_t* origin() const { return buffer.data() + kPyramidBorder * stride + kPyramidBorder; }
  std::uint8_t* origin() { return buffer.data() + kPyramidBorder * stride + kPyramidBorder; }
  const float* valuesOrigin() const { return values.data() + kPyramidBorder * stride + kPyramidBorder; }
  float* valuesOrigin() { return values.data() + kPyramidBorder * stride + kPyramidBorder; }
  /// Pixel (x, y), border included (every level).
  float at(int x, int y) const { return valuesOrigin()[y * stride + x]; }
  void resize(int w, int h, bool with_bytes);
};

class ImagePyramid {
 public:
  /// Builds levels 0..levels from `image` (level 0 is a padded copy). Without `base_bytes`
  /// the base keeps floats only (`buffer` empty): what LK and Harris read; the anchored
  /// refinement and the affine LK need the bytes.
  void build(const ImageU8& image, int levels, bool base_bytes = true);
  int levels() const { return static_cast<int>(levels_.size()); }
  const PaddedImage& level(int i) const { return levels_[static_cast<std::size_t>(i)]; }

 private:
  std::vector<PaddedImage> levels_;
  std::vector<float> even_, odd_;  // one row's vertical sums, de-interleaved (build)
};

}  // namespace mcvio::fe
