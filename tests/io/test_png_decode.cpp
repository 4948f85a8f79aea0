// The 8-bit grey PNG fast path against libpng (through OpenCV) as the reference decoder:
// every row filter, several IDAT chunks, real EuRoC frames, and the errors for damaged files.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <png.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>

#include "../../src/io/png_gray8.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/io/image_io.hpp"
#include "test_support.hpp"

namespace mcvio {
namespace {

std::vector<std::uint8_t> fileBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeBytes(const std::filesystem::path& p, const std::vector<std::uint8_t>& b) {
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// Texture with smooth gradients and noise, so every filter type has something to predict.
ImageU8 testImage(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-20, 20);
  ImageU8 img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.row(y)[x] = static_cast<std::uint8_t>(std::clamp((x * 3 + y * 2) % 256 + noise(rng), 0, 255));
  return img;
}

// Writes with libpng and the given row filters (PNG_FILTER_* mask) and a small IDAT size,
// so the data spans several chunks.
void writeWithFilters(const std::filesystem::path& path, const ImageU8& img, int filters, int bit_depth = 8, int colour = PNG_COLOR_TYPE_GRAY) {
  std::FILE* f = std::fopen(path.string().c_str(), "wb");
  ASSERT_NE(f, nullptr);
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  ASSERT_EQ(setjmp(png_jmpbuf(png)), 0);
  png_init_io(png, f);
  png_set_IHDR(png, info, img.width, img.height, bit_depth, colour, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_BASE,
               PNG_FILTER_TYPE_BASE);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, filters);
  png_set_compression_buffer_size(png, 4096);
  png_write_info(png, info);
  std::vector<std::uint8_t> row(static_cast<std::size_t>(img.width) * 3);
  for (int y = 0; y < img.height; ++y) {
    if (colour == PNG_COLOR_TYPE_RGB) {
      for (int x = 0; x < img.width; ++x) row[3 * x] = row[3 * x + 1] = row[3 * x + 2] = img.row(y)[x];
      png_write_row(png, row.data());
    } else {
      png_write_row(png, const_cast<std::uint8_t*>(img.row(y)));
    }
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
}

void expectSameAsOpenCv(const std::filesystem::path& path) {
  const cv::Mat ref = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(ref.empty());
  const auto img = detail::decodePngGray8(fileBytes(path), path.string());
  ASSERT_TRUE(img.has_value()) << path;
  ASSERT_EQ(img->width, ref.cols);
  ASSERT_EQ(img->height, ref.rows);
  for (int y = 0; y < ref.rows; ++y)
    ASSERT_EQ(std::memcmp(img->row(y), ref.ptr<std::uint8_t>(y), static_cast<std::size_t>(ref.cols)), 0) << path << " row " << y;
}

TEST(PngGray8, EveryRowFilterDecodesLikeLibpng) {
  const auto dir = test::tempDir("png_filters");
  const ImageU8 img = testImage(97, 61, 1);  // odd sizes: no accidental alignment
  const std::pair<int, const char*> filters[] = {{PNG_FILTER_NONE, "none"},   {PNG_FILTER_SUB, "sub"},
                                                 {PNG_FILTER_UP, "up"},       {PNG_FILTER_AVG, "avg"},
                                                 {PNG_FILTER_PAETH, "paeth"}, {PNG_ALL_FILTERS, "all"}};
  for (const auto& [f, name] : filters) {
    const auto p = dir / (std::string(name) + ".png");
    writeWithFilters(p, img, f);
    expectSameAsOpenCv(p);
    // And the pixels are the ones written (lossless round trip).
    const ImageU8 back = readImageGray(p);
    for (int y = 0; y < img.height; ++y) ASSERT_EQ(std::memcmp(back.row(y), img.row(y), img.width), 0) << name;
  }
}

TEST(PngGray8, OwnWriterRoundTrips) {
  const auto dir = test::tempDir("png_own");
  const ImageU8 img = testImage(752, 480, 2);
  writePng(dir / "a.png", img);
  expectSameAsOpenCv(dir / "a.png");
}

TEST(PngGray8, OtherPngsGoToTheGeneralDecoder) {
  const auto dir = test::tempDir("png_other");
  const ImageU8 img = testImage(40, 30, 3);
  writeWithFilters(dir / "rgb.png", img, PNG_ALL_FILTERS, 8, PNG_COLOR_TYPE_RGB);
  EXPECT_FALSE(detail::decodePngGray8(fileBytes(dir / "rgb.png"), "rgb.png").has_value());
  // readImageGray still reads it, converted to grey (equal channels: equal grey).
  const ImageU8 back = readImageGray(dir / "rgb.png");
  ASSERT_EQ(back.width, 40);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) ASSERT_NEAR(back.row(y)[x], img.row(y)[x], 1);
  EXPECT_FALSE(detail::decodePngGray8({1, 2, 3}, "junk").has_value());
}

TEST(PngGray8, DamagedFilesFailWithTheirName) {
  const auto dir = test::tempDir("png_damaged");
  const ImageU8 img = testImage(120, 80, 4);
  writeWithFilters(dir / "ok.png", img, PNG_ALL_FILTERS);
  const auto good = fileBytes(dir / "ok.png");
  // A flipped byte in the middle of the compressed data: inflate or its Adler-32 fails.
  auto flipped = good;
  flipped[flipped.size() / 2] ^= 0x5a;
  writeBytes(dir / "flipped.png", flipped);
  try {
    readImageGray(dir / "flipped.png");
    FAIL() << "corrupt PNG decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("flipped.png"), std::string::npos) << e.what();
  }
  // Cut short, then given a valid IEND so only the chunk structure tells.
  std::vector<std::uint8_t> cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(good.size() / 2));
  const std::uint8_t iend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  cut.insert(cut.end(), iend, iend + 12);
  writeBytes(dir / "cut.png", cut);
  EXPECT_THROW(readImageGray(dir / "cut.png"), Error);
  // Cut with no IEND at all.
  writeBytes(dir / "short.png", std::vector<std::uint8_t>(good.begin(), good.begin() + 100));
  EXPECT_THROW(readImageGray(dir / "short.png"), Error);
}

// Found by fuzz/fuzz_image.cpp: OpenCV, given bytes that are none of the formats it is meant
// for, tries every decoder it has, and GDCM's DICOM reader aborts the process on a malformed
// file. Such bytes are refused before OpenCV sees them.
TEST(PngGray8, BytesOfNoDatasetFormatAreRefusedBeforeOpenCv) {
  const auto dir = test::tempDir("png_not_image");
  std::vector<std::uint8_t> dicom(132, 0xC4);
  dicom[0] = 'P', dicom[1] = '4', dicom[2] = 'A';  // 'P4' without the space PNM needs
  std::memcpy(dicom.data() + 128, "DICM", 4);
  writeBytes(dir / "dicom.png", dicom);
  try {
    readImageGray(dir / "dicom.png");
    FAIL() << "decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("dicom.png: not an image"), std::string::npos) << e.what();
  }
  // A PGM still decodes through OpenCV.
  std::vector<std::uint8_t> pgm = {'P', '5', '\n', '3', ' ', '2', '\n', '2', '5', '5', '\n', 1, 2, 3, 4, 5, 6};
  writeBytes(dir / "a.pgm", pgm);
  const ImageU8 img = readImageGray(dir / "a.pgm");
  ASSERT_EQ(img.width, 3);
  ASSERT_EQ(img.height, 2);
  EXPECT_EQ(img.pixels, std::vector<std::uint8_t>({1, 2, 3, 4, 5, 6}));
  int w = 0, h = 0;
  EXPECT_THROW(readPng16(dir / "a.pgm", w, h), Error);
}

// A header may claim what the data cannot hold: 65536 x 65536 pixels in a few bytes of
// deflate (which expands at most 1032:1) is refused before 4 GiB are allocated for it.
TEST(PngGray8, AHeaderClaimingMoreThanItsDataCanHoldIsRefused) {
  const auto dir = test::tempDir("png_huge");
  writeWithFilters(dir / "ok.png", testImage(8, 8, 1), PNG_ALL_FILTERS);
  auto bytes = fileBytes(dir / "ok.png");
  // IHDR's width and height (big-endian, at bytes 16 and 20), its CRC left stale: the fast
  // path does not check chunk CRCs, the size test comes first.
  for (int k : {16, 20}) bytes[k] = 0, bytes[k + 1] = 1, bytes[k + 2] = 0, bytes[k + 3] = 0;
  try {
    (void)detail::decodePngGray8(bytes, "huge.png");
    FAIL() << "decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot hold 65536x65536 pixels"), std::string::npos) << e.what();
  }
}

TEST(PngGray8, UnfilterMatchesTheSpecificationByHand) {
  // PNG spec, filter type 4 (Paeth) and 3 (average) on a tiny row pair.
  const std::uint8_t prior[4] = {10, 200, 30, 40};
  const std::uint8_t src[4] = {5, 250, 7, 1};
  std::uint8_t out[4];
  detail::unfilterRowGray8(3, src, prior, out, 4);
  // x0: 5 + (0 + 10)/2 = 10; x1: 250 + (10 + 200)/2 = 355 -> 99; x2: 7 + (99 + 30)/2 = 71; x3: 1 + (71 + 40)/2 = 56
  EXPECT_EQ(out[0], 10);
  EXPECT_EQ(out[1], 99);
  EXPECT_EQ(out[2], 71);
  EXPECT_EQ(out[3], 56);
  detail::unfilterRowGray8(4, src, prior, out, 4);
  // x0: a=0 b=10 c=0 -> p=10, picks b=10 -> 15; x1: a=15 b=200 c=10 -> p=205, pb=5 -> 200+250=450 -> 194;
  // x2: a=194 b=30 c=200 -> p=24, pa=170 pb=6 pc=176 -> b=30 -> 37; x3: a=37 b=40 c=30 -> p=47, pa=10 pb=7 pc=17 -> b -> 41
  EXPECT_EQ(out[0], 15);
  EXPECT_EQ(out[1], 194);
  EXPECT_EQ(out[2], 37);
  EXPECT_EQ(out[3], 41);
  EXPECT_THROW(detail::unfilterRowGray8(5, src, prior, out, 4), Error);
}

TEST(PngGray8, RealEurocFramesDecodeLikeLibpng) {
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro/mav0/cam0/data");
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".png") continue;
    expectSameAsOpenCv(e.path());
    if (++n == 5) break;
  }
  EXPECT_EQ(n, 5);
}

}  // namespace
}  // namespace mcvio
