#pragma once
// 8-bit grey image files (PNG and whatever else OpenCV's imgcodecs decodes).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "mcvio/core/image.hpp"

namespace mcvio {

/// Decodes to 8-bit grey (colour is converted). Throws mcvio::Error naming the file when it
/// is missing, truncated or not an image.
ImageU8 readImageGray(const std::filesystem::path& path);
/// The same for an image's bytes held in memory (a ROS CompressedImage); `source` names it in
/// errors.
ImageU8 decodeImageGray(const std::vector<std::uint8_t>& bytes, const std::string& source);
/// Writes a PNG (compression level 1: fast, still lossless).
void writePng(const std::filesystem::path& path, const ImageU8& image);

/// 16-bit single-channel PNG (the simulator's range images), row-major, width*height values.
void writePng16(const std::filesystem::path& path, int width, int height, const std::vector<std::uint16_t>& values);
std::vector<std::uint16_t> readPng16(const std::filesystem::path& path, int& width, int& height);

}  // namespace mcvio
