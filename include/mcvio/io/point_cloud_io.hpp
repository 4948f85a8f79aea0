#pragma once
// PLY point clouds (ASCII and binary little-endian), x y z with optional nx ny nz normals and
// red green blue.
#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "mcvio/core/geometry.hpp"

namespace mcvio {

struct PointCloud {
  std::vector<Vec3> points;
  std::vector<std::array<std::uint8_t, 3>> colors;  ///< empty or one per point
  std::vector<Vec3> normals;                        ///< empty or one unit normal per point (nx ny nz)
};

/// Writes binary little-endian by default (compact, fast); `ascii` for people and diff tools.
void writePly(const std::filesystem::path& path, const PointCloud& cloud, bool ascii = false);
/// Reads vertex x, y, z (float or double) and red, green, blue if present; other vertex
/// properties and elements are skipped. Errors name the file and the header line or vertex.
PointCloud readPly(const std::filesystem::path& path);

}  // namespace mcvio
