#pragma once
// 8-bit single-channel image with its own storage. Dependency-free (no OpenCV, no Eigen) so
// that the front-end core and its CUDA backend build with only a compiler.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace mcvio {

struct ImageU8 {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  ///< row-major, stride == width

  ImageU8() = default;
  ImageU8(int w, int h, std::uint8_t fill = 0)
      : width(w), height(h), pixels(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), fill) {}

  bool empty() const { return width <= 0 || height <= 0; }
  std::uint8_t& at(int x, int y) { return pixels[static_cast<std::size_t>(y) * width + x]; }
  std::uint8_t at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
  const std::uint8_t* row(int y) const { return pixels.data() + static_cast<std::size_t>(y) * width; }
  std::uint8_t* row(int y) { return pixels.data() + static_cast<std::size_t>(y) * width; }
};

using ImageU8Ptr = std::shared_ptr<const ImageU8>;

}  // namespace mcvio
