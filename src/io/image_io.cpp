#include "mcvio/io/image_io.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <png.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <iterator>

#include "mcvio/core/error.hpp"
#include "png_gray8.hpp"

namespace mcvio {

namespace {

bool startsWith(const std::vector<std::uint8_t>& b, std::initializer_list<std::uint8_t> magic) {
  return b.size() >= magic.size() && std::equal(magic.begin(), magic.end(), b.begin());
}
bool isPng(const std::vector<std::uint8_t>& b) { return startsWith(b, {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'}); }

// The image formats camera datasets come in, told by their first bytes. Only these reach
// OpenCV: given other bytes it tries every decoder it was built with (DICOM, JPEG 2000,
// OpenEXR, Radiance, ...), and one of those aborts the process on a malformed file instead
// of failing (GDCM's assertions: found by fuzz/fuzz_image.cpp). Each test is the signature
// OpenCV's own decoder for the format checks, so that no other decoder gets the bytes.
bool isDatasetImageFormat(const std::vector<std::uint8_t>& b) {
  const bool pnm = b.size() >= 3 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6' && std::isspace(b[2]);
  return isPng(b) || startsWith(b, {0xFF, 0xD8, 0xFF}) /* JPEG */ || pnm || startsWith(b, {'B', 'M'}) ||
         startsWith(b, {'I', 'I', '*', 0}) || startsWith(b, {'M', 'M', 0, '*'}) /* TIFF */;
}

// The whole file, for one read and one decode from memory.
std::vector<std::uint8_t> fileBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw Error(path.string(), std::filesystem::exists(path) ? "cannot open image" : "image file not found");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(in.tellg()));
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size())))
    throw Error(path.string(), "cannot read image");
  return bytes;
}

}  // namespace

ImageU8 readImageGray(const std::filesystem::path& path) {
  return decodeImageGray(fileBytes(path), path);
}

ImageU8 decodeImageGray(const std::vector<std::uint8_t>& bytes, const std::string& source) {
  if (bytes.empty()) throw Error(source, "empty image (0 bytes)");
  // PNG: the IEND chunk must close the file, else the image is truncated (libpng may still
  // decode the rows it has and fill the rest, which would be silent garbage).
  static const std::uint8_t kIend[8] = {'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  if (isPng(bytes) && (bytes.size() < 20 || std::memcmp(bytes.data() + bytes.size() - 8, kIend, 8) != 0))
    throw Error(source, "truncated PNG (no IEND chunk at the end of the file)");
  if (auto img = detail::decodePngGray8(bytes, source)) return std::move(*img);
  if (!isDatasetImageFormat(bytes)) throw Error(source, "not an image (neither PNG, JPEG, PNM, BMP nor TIFF)");
  cv::Mat m;
  try {
    m = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    // OpenCV's message is a multi-line assertion; the log keeps its first line.
    const std::string what = e.what();
    throw Error(source, "cannot decode image: " + what.substr(0, what.find('\n')));
  }
  if (m.empty() || m.type() != CV_8UC1) throw Error(source, "cannot decode image (corrupt or not an image)");
  ImageU8 img(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) std::memcpy(img.row(y), m.ptr<std::uint8_t>(y), static_cast<std::size_t>(m.cols));
  return img;
}

namespace {

// PNG writing through libpng directly, for two settings OpenCV does not expose: one fixed
// row filter (libpng's adaptive choice tries all five on every row, a third of the encoding
// time) and the deflate strategy. Lossless either way.
void writePngRaw(const std::filesystem::path& path, int width, int height, int bit_depth, const std::uint8_t* rows,
                 std::size_t row_bytes, int strategy) {
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  std::FILE* f = std::fopen(path.string().c_str(), "wb");
  if (!f) throw Error(path.string(), "cannot write image");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    throw Error(path.string(), "cannot start the PNG encoder");
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    throw Error(path.string(), "PNG encoding failed (disk full?)");
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), bit_depth, PNG_COLOR_TYPE_GRAY,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
  png_set_compression_level(png, 1);
  png_set_compression_strategy(png, strategy);
  png_write_info(png, info);
  if (bit_depth == 16) png_set_swap(png);  // PNG stores big-endian samples
  for (int y = 0; y < height; ++y) png_write_row(png, const_cast<std::uint8_t*>(rows + static_cast<std::size_t>(y) * row_bytes));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(f) != 0) throw Error(path.string(), "write failed");
}

}  // namespace

void writePng(const std::filesystem::path& path, const ImageU8& image) {
  if (image.empty()) throw Error(path.string(), "refusing to write an empty image");
  // Huffman-only deflate: camera noise defeats LZ77 matching anyway, and it is several times
  // faster than the default for a few percent more bytes.
  writePngRaw(path, image.width, image.height, 8, image.pixels.data(), static_cast<std::size_t>(image.width), Z_HUFFMAN_ONLY);
}

void writePng16(const std::filesystem::path& path, int width, int height, const std::vector<std::uint16_t>& values) {
  if (static_cast<std::size_t>(width) * static_cast<std::size_t>(height) != values.size() || values.empty())
    throw Error(path.string(), "16-bit image size does not match its data");
  // Range images are smooth: after the row filter the residuals come in runs, which RLE codes
  // quickly and compactly.
  writePngRaw(path, width, height, 16, reinterpret_cast<const std::uint8_t*>(values.data()), 2u * static_cast<std::size_t>(width),
              Z_RLE);
}

std::vector<std::uint16_t> readPng16(const std::filesystem::path& path, int& width, int& height) {
  const std::vector<std::uint8_t> bytes = fileBytes(path);
  if (!isPng(bytes)) throw Error(path.string(), "not a PNG file");
  const cv::Mat m = cv::imdecode(bytes, cv::IMREAD_ANYDEPTH);
  if (m.empty() || m.type() != CV_16UC1) throw Error(path.string(), "not a 16-bit single-channel PNG");
  width = m.cols;
  height = m.rows;
  std::vector<std::uint16_t> out(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y) std::memcpy(out.data() + static_cast<std::size_t>(y) * width, m.ptr<std::uint16_t>(y), 2u * width);
  return out;
}

}  // namespace mcvio
