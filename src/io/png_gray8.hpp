#pragma once
// The 8-bit grey PNG fast path of readImageGray (internal to mcvio_io; tested directly).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/core/image.hpp"

namespace mcvio::detail {

/// Decodes an 8-bit grey, non-interlaced PNG held in `bytes`. nullopt when the file is some
/// other PNG (colour, 16-bit, palette, interlaced) or not a PNG: the caller decodes it the
/// general way. Throws mcvio::Error naming `path` when it is such a PNG but truncated or
/// corrupt.
std::optional<ImageU8> decodePngGray8(const std::vector<std::uint8_t>& bytes, const std::string& path);

/// Undoes one PNG row filter (0 none, 1 sub, 2 up, 3 average, 4 Paeth) for one byte per pixel.
void unfilterRowGray8(int filter, const std::uint8_t* src, const std::uint8_t* prior, std::uint8_t* dst, int width);

}  // namespace mcvio::detail
