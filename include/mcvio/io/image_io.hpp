#pragma once
// 8-bit grey image files (PNG and whatever else OpenCV's imgcodecs decodes).
#include <filesystem>

#include "mcvio/core/image.hpp"

namespace mcvio {

/// Decodes to 8-bit grey (colour is converted). Throws mcvio::Error naming the file when it
/// is missing, truncated or not an image.
ImageU8 readImageGray(const std::filesystem::path& path);
/// Writes a PNG (compression level 1: fast, still lossless).
void writePng(const std::filesystem::path& path, const ImageU8& image);

}  // namespace mcvio
