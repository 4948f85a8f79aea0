#include "mcvio/io/image_io.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstring>
#include <fstream>
#include <iterator>

#include "mcvio/core/error.hpp"

namespace mcvio {

ImageU8 readImageGray(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string(), std::filesystem::exists(path) ? "cannot open image" : "image file not found");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // PNG: the IEND chunk must close the file, else the image is truncated (libpng may still
  // decode the rows it has and fill the rest, which would be silent garbage).
  static const std::uint8_t kPngMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static const std::uint8_t kIend[8] = {'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  if (bytes.size() >= 8 && std::memcmp(bytes.data(), kPngMagic, 8) == 0 &&
      (bytes.size() < 20 || std::memcmp(bytes.data() + bytes.size() - 8, kIend, 8) != 0))
    throw Error(path.string(), "truncated PNG (no IEND chunk at the end of the file)");
  cv::Mat m;
  try {
    m = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw Error(path.string(), std::string("cannot decode image: ") + e.what());
  }
  if (m.empty() || m.type() != CV_8UC1) throw Error(path.string(), "cannot decode image (corrupt or not an image)");
  ImageU8 img(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) std::memcpy(img.row(y), m.ptr<std::uint8_t>(y), static_cast<std::size_t>(m.cols));
  return img;
}

void writePng(const std::filesystem::path& path, const ImageU8& image) {
  if (image.empty()) throw Error(path.string(), "refusing to write an empty image");
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  const cv::Mat m(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.pixels.data()));
  bool ok = false;
  try {
    // Huffman-only deflate: camera noise defeats LZ77 matching anyway, and it is several
    // times faster than level 1 for a few percent more bytes.
    ok = cv::imwrite(path.string(), m, {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY, cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY});
  } catch (const cv::Exception& e) {
    throw Error(path.string(), std::string("cannot write image: ") + e.what());
  }
  if (!ok) throw Error(path.string(), "cannot write image");
}

void writePng16(const std::filesystem::path& path, int width, int height, const std::vector<std::uint16_t>& values) {
  if (static_cast<std::size_t>(width) * static_cast<std::size_t>(height) != values.size() || values.empty())
    throw Error(path.string(), "16-bit image size does not match its data");
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  const cv::Mat m(height, width, CV_16UC1, const_cast<std::uint16_t*>(values.data()));
  if (!cv::imwrite(path.string(), m, {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY, cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY}))
    throw Error(path.string(), "cannot write image");
}

std::vector<std::uint16_t> readPng16(const std::filesystem::path& path, int& width, int& height) {
  if (!std::filesystem::exists(path)) throw Error(path.string(), "image file not found");
  const cv::Mat m = cv::imread(path.string(), cv::IMREAD_ANYDEPTH);
  if (m.empty() || m.type() != CV_16UC1) throw Error(path.string(), "not a 16-bit single-channel PNG");
  width = m.cols;
  height = m.rows;
  std::vector<std::uint16_t> out(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y) std::memcpy(out.data() + static_cast<std::size_t>(y) * width, m.ptr<std::uint16_t>(y), 2u * width);
  return out;
}

}  // namespace mcvio
