// Fast path for the images a VIO dataset is made of: 8-bit grey, non-interlaced PNG (EuRoC,
// the simulator). libdeflate inflates the whole IDAT stream in one call (2-3x zlib's
// streaming inflate, which with libpng's row unfiltering was half of `mcvio bench frontend`'s
// time), and the five row filters are undone here. Anything else — colour, 16 bit,
// interlacing, palettes — is left to the general decoder.
#include "png_gray8.hpp"

#include <libdeflate.h>

#include <cstring>
#include <memory>
#include <string>

#include "mcvio/core/error.hpp"

namespace mcvio::detail {

namespace {

std::uint32_t be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}

struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

libdeflate_decompressor* threadDecompressor() {
  thread_local std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> d(libdeflate_alloc_decompressor());
  return d.get();
}

int paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = p > a ? p - a : a - p, pb = p > b ? p - b : b - p, pc = p > c ? p - c : c - p;
  if (pa <= pb && pa <= pc) return a;
  return pb <= pc ? b : c;
}

}  // namespace

void unfilterRowGray8(int filter, const std::uint8_t* src, const std::uint8_t* prior, std::uint8_t* dst, int width) {
  // One byte per pixel: the left neighbour is the previous byte. `prior` is the row above,
  // already unfiltered (all zeros for the first row).
  switch (filter) {
    case 0:
      std::memcpy(dst, src, static_cast<std::size_t>(width));
      return;
    case 1: {
      std::uint8_t left = 0;
      for (int x = 0; x < width; ++x) dst[x] = left = static_cast<std::uint8_t>(src[x] + left);
      return;
    }
    case 2:
      for (int x = 0; x < width; ++x) dst[x] = static_cast<std::uint8_t>(src[x] + prior[x]);
      return;
    case 3: {
      int left = 0;
      for (int x = 0; x < width; ++x) dst[x] = static_cast<std::uint8_t>(left = (src[x] + ((left + prior[x]) >> 1)) & 0xff);
      return;
    }
    case 4: {
      int left = 0, upleft = 0;
      for (int x = 0; x < width; ++x) {
        const int up = prior[x];
        left = (src[x] + paeth(left, up, upleft)) & 0xff;
        dst[x] = static_cast<std::uint8_t>(left);
        upleft = up;
      }
      return;
    }
    default:
      throw Error("PNG", "unknown row filter type " + std::to_string(filter));
  }
}

std::optional<ImageU8> decodePngGray8(const std::vector<std::uint8_t>& bytes, const std::string& path) {
  static const std::uint8_t kMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (bytes.size() < 8 + 25 || std::memcmp(bytes.data(), kMagic, 8) != 0) return std::nullopt;
  const std::uint8_t* p = bytes.data() + 8;
  const std::uint8_t* end = bytes.data() + bytes.size();
  // IHDR comes first and is 13 bytes.
  if (be32(p) != 13 || std::memcmp(p + 4, "IHDR", 4) != 0) throw Error(path, "corrupt PNG (IHDR is not the first chunk)");
  const std::uint8_t* h = p + 8;
  const std::uint32_t width = be32(h), height = be32(h + 4);
  const int bit_depth = h[8], colour = h[9], compression = h[10], filter_method = h[11], interlace = h[12];
  if (width == 0 || height == 0 || width > (1u << 16) || height > (1u << 16))
    throw Error(path, "PNG size " + std::to_string(width) + "x" + std::to_string(height) + " is out of range");
  if (bit_depth != 8 || colour != 0 || compression != 0 || filter_method != 0 || interlace != 0) return std::nullopt;
  p += 8 + 13 + 4;

  // Collect the IDAT payload (one chunk in place, several concatenated), up to IEND.
  const std::uint8_t* single = nullptr;
  std::size_t single_len = 0, idat_chunks = 0;
  std::vector<std::uint8_t> joined;
  bool iend = false;
  while (!iend) {
    if (end - p < 12) throw Error(path, "truncated PNG (a chunk header runs past the end of the file)");
    const std::uint32_t len = be32(p);
    const std::uint8_t* type = p + 4;
    if (len > static_cast<std::size_t>(end - p) - 12)
      throw Error(path, "truncated PNG (chunk '" + std::string(reinterpret_cast<const char*>(type), 4) + "' runs past the end of the file)");
    const std::uint8_t* data = p + 8;
    if (std::memcmp(type, "IDAT", 4) == 0) {
      if (idat_chunks++ == 0) {
        single = data, single_len = len;
      } else {
        if (idat_chunks == 2) joined.assign(single, single + single_len);
        joined.insert(joined.end(), data, data + len);
      }
    } else if (std::memcmp(type, "IEND", 4) == 0) {
      iend = true;
    } else if (!(type[0] & 0x20)) {
      return std::nullopt;  // a critical chunk this path does not know (e.g. PLTE): general decoder
    }
    p = data + len + 4;
  }
  if (idat_chunks == 0) throw Error(path, "corrupt PNG (no image data)");
  const std::uint8_t* z = idat_chunks == 1 ? single : joined.data();
  const std::size_t z_len = idat_chunks == 1 ? single_len : joined.size();

  const std::size_t row_bytes = static_cast<std::size_t>(width) + 1;
  // Deflate expands at most 1032:1, so data this short cannot hold the rows the header
  // claims: refused before anything is sized by the header (a 60-byte file claiming
  // 65536 x 65536 pixels would otherwise take 4 GiB first).
  if (row_bytes * height > 1032 * z_len + 1032)
    throw Error(path, "truncated PNG (" + std::to_string(z_len) + " bytes of image data cannot hold " + std::to_string(width) +
                          "x" + std::to_string(height) + " pixels)");
  thread_local std::vector<std::uint8_t> raw;
  raw.resize(row_bytes * height);
  // Exact output size required, and the zlib wrapper's Adler-32 is verified: corrupt or
  // short data fails here rather than decoding to garbage.
  const libdeflate_result r = libdeflate_zlib_decompress(threadDecompressor(), z, z_len, raw.data(), raw.size(), nullptr);
  if (r != LIBDEFLATE_SUCCESS)
    throw Error(path, r == LIBDEFLATE_SHORT_OUTPUT ? "truncated PNG (image data ends before the last row)"
                                                   : "corrupt PNG (image data does not inflate or fails its checksum)");
  ImageU8 img(static_cast<int>(width), static_cast<int>(height));
  thread_local std::vector<std::uint8_t> zeros;
  zeros.assign(width, 0);
  const std::uint8_t* prior = zeros.data();
  for (std::uint32_t y = 0; y < height; ++y) {
    const std::uint8_t* row = raw.data() + y * row_bytes;
    if (row[0] > 4) throw Error(path, "corrupt PNG (row " + std::to_string(y) + " has filter type " + std::to_string(row[0]) + ")");
    std::uint8_t* dst = img.row(static_cast<int>(y));
    unfilterRowGray8(row[0], row + 1, prior, dst, static_cast<int>(width));
    prior = dst;
  }
  return img;
}

}  // namespace mcvio::detail
