#pragma once
// Harris corner detection: Sobel gradients, a box-summed structure tensor, the response
// det - k tr^2, a threshold relative to the frame's strongest response, and non-maximum
// suppression. Buffers are kept between calls.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "mcvio/frontend/image_pyramid.hpp"

namespace mcvio::fe {

struct Corner {
  float x = 0, y = 0;  ///< pixel coordinates in the image the detector ran on
  float score = 0;     ///< Harris response
};

struct HarrisOptions {
  int block_size = 3;     ///< structure-tensor window (odd)
  float k = 0.04f;
  float quality = 0.01f;  ///< threshold = quality * max response
  int nms_radius = 2;     ///< a corner must be the maximum of its (2r+1)^2 neighbourhood
  int border = 8;         ///< no corners closer than this to the image edge
};

/// The pixel of highest Harris response (block_size window, k) within +-radius of (x, y) in
/// a full-resolution image (row-major, `stride` bytes per row). Corners found on a coarser
/// pyramid level land on the base level only to within 2^level pixels, often beside the
/// true corner on an edge, where LK then slides; this puts them back on the corner.
/// Positions too close to the border to evaluate are returned unchanged.
void refineCorner(const std::uint8_t* image, int width, int height, int stride, int radius, const HarrisOptions& options,
                  float& x, float& y);
/// refineCorner() for each of n corners (x and y in place, scores untouched), the same
/// results; every corner's pixels are asked of memory first, so that their reads overlap.
void refineCorners(const std::uint8_t* image, int width, int height, int stride, int radius, const HarrisOptions& options,
                   Corner* corners, std::size_t n);

class HarrisDetector {
 public:
  /// Corners of `image`; `mask` (same size, row-major, may be null) keeps only pixels where
  /// it is non-zero. Output is in row-major scan order.
  void detect(const PaddedImage& image, const std::uint8_t* mask, const HarrisOptions& options, std::vector<Corner>& out);
  /// The response image of the last detect() (width*height, 0 outside the valid area).
  const std::vector<float>& response() const { return response_; }

 private:
  // The response image; rings of rows: Sobel products, row maxima; a row of column sums.
  std::vector<float> response_, ring_, col_, hmax_;
  std::vector<const float*> rows_;
};

}  // namespace mcvio::fe
