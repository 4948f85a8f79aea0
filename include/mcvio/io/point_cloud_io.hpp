#pragma once
// PLY point clouds (ASCII and binary little-endian), x y z with optional nx ny nz normals,
// red green blue and a time t.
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
  std::vector<double> times;                        ///< empty or one per point [s] (property double t; mcvio's landmarks: their host frame's time)
};

/// The colour of camera slot k's landmarks in `points.ply` and of camera k in the report (eight
/// distinct colours, repeating).
std::array<std::uint8_t, 3> cameraColor(int k);

/// Writes binary little-endian by default (compact, fast); `ascii` for people and diff tools.
void writePly(const std::filesystem::path& path, const PointCloud& cloud, bool ascii = false);
/// Reads vertex x, y, z (float or double) and nx, ny, nz, red, green, blue and t if present; other vertex
/// properties and elements are skipped. Errors name the file and the header line or vertex.
PointCloud readPly(const std::filesystem::path& path);

}  // namespace mcvio
