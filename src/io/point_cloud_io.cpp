#include "mcvio/io/point_cloud_io.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include "mcvio/core/error.hpp"

namespace fs = std::filesystem;

namespace mcvio {

std::array<std::uint8_t, 3> cameraColor(int k) {
  static constexpr std::uint8_t kColors[8][3] = {{0x1f, 0x77, 0xb4}, {0xff, 0x7f, 0x0e}, {0x2c, 0xa0, 0x2c}, {0xd6, 0x27, 0x28},
                                                 {0x94, 0x67, 0xbd}, {0x8c, 0x56, 0x4b}, {0xe3, 0x77, 0xc2}, {0x7f, 0x7f, 0x7f}};
  const auto& c = kColors[static_cast<std::size_t>(((k % 8) + 8) % 8)];
  return {c[0], c[1], c[2]};
}

void writePly(const fs::path& path, const PointCloud& cloud, bool ascii) {
  if (!cloud.colors.empty() && cloud.colors.size() != cloud.points.size())
    throw Error(path.string(), "point cloud has " + std::to_string(cloud.colors.size()) + " colours for " +
                                   std::to_string(cloud.points.size()) + " points");
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path.string(), "cannot write file");
  const bool rgb = !cloud.colors.empty();
  const bool nrm = !cloud.normals.empty();
  if (nrm && cloud.normals.size() != cloud.points.size())
    throw Error(path.string(), "point cloud has " + std::to_string(cloud.normals.size()) + " normals for " +
                                   std::to_string(cloud.points.size()) + " points");
  const bool tim = !cloud.times.empty();
  if (tim && cloud.times.size() != cloud.points.size())
    throw Error(path.string(), "point cloud has " + std::to_string(cloud.times.size()) + " times for " +
                                   std::to_string(cloud.points.size()) + " points");
  out << "ply\nformat " << (ascii ? "ascii" : "binary_little_endian") << " 1.0\ncomment written by mcvio\n"
      << "element vertex " << cloud.points.size() << "\nproperty double x\nproperty double y\nproperty double z\n";
  if (nrm) out << "property double nx\nproperty double ny\nproperty double nz\n";
  if (rgb) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (tim) out << "property double t\n";
  out << "end_header\n";
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const Vec3& p = cloud.points[i];
    if (ascii) {
      char buf[128];
      std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g", p.x(), p.y(), p.z());
      out << buf;
      if (nrm) {
        std::snprintf(buf, sizeof buf, " %.9g %.9g %.9g", cloud.normals[i].x(), cloud.normals[i].y(), cloud.normals[i].z());
        out << buf;
      }
      if (rgb) out << ' ' << int(cloud.colors[i][0]) << ' ' << int(cloud.colors[i][1]) << ' ' << int(cloud.colors[i][2]);
      if (tim) {
        std::snprintf(buf, sizeof buf, " %.17g", cloud.times[i]);
        out << buf;
      }
      out << '\n';
    } else {
      out.write(reinterpret_cast<const char*>(p.data()), 3 * sizeof(double));
      if (nrm) out.write(reinterpret_cast<const char*>(cloud.normals[i].data()), 3 * sizeof(double));
      if (rgb) out.write(reinterpret_cast<const char*>(cloud.colors[i].data()), 3);
      if (tim) out.write(reinterpret_cast<const char*>(&cloud.times[i]), sizeof(double));
    }
  }
  if (!out) throw Error(path.string(), "write failed");
}

namespace {
struct Property {
  std::string name, type;
  int size() const {
    if (type == "char" || type == "uchar" || type == "int8" || type == "uint8") return 1;
    if (type == "short" || type == "ushort" || type == "int16" || type == "uint16") return 2;
    if (type == "int" || type == "uint" || type == "float" || type == "int32" || type == "uint32" || type == "float32") return 4;
    if (type == "double" || type == "float64") return 8;
    return 0;
  }
  double decode(const char* p) const {
    if (type == "float" || type == "float32") { float v; std::memcpy(&v, p, 4); return v; }
    if (type == "double" || type == "float64") { double v; std::memcpy(&v, p, 8); return v; }
    if (type == "uchar" || type == "uint8") return static_cast<unsigned char>(*p);
    if (type == "char" || type == "int8") return static_cast<signed char>(*p);
    if (type == "short" || type == "int16") { std::int16_t v; std::memcpy(&v, p, 2); return v; }
    if (type == "ushort" || type == "uint16") { std::uint16_t v; std::memcpy(&v, p, 2); return v; }
    if (type == "int" || type == "int32") { std::int32_t v; std::memcpy(&v, p, 4); return v; }
    std::uint32_t v; std::memcpy(&v, p, 4); return v;
  }
};
}  // namespace

PointCloud readPly(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string src = path.string();
  if (!in) throw Error(src, fs::exists(path) ? "cannot open file" : "file not found");
  std::string line;
  std::size_t lineno = 0;
  auto header = [&] {
    if (!std::getline(in, line)) throw Error(atLine(src, lineno), "PLY header ends early");
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
  };
  header();
  if (line != "ply") throw Error(atLine(src, 1), "not a PLY file (no 'ply' magic)");
  bool ascii = false, in_vertex = false, seen_vertex = false, seen_format = false;
  std::size_t vertices = 0;
  std::vector<Property> props;
  while (true) {
    header();
    std::istringstream is(line);
    std::string word;
    is >> word;
    if (word == "format") {
      std::string fmt;
      is >> fmt;
      if (fmt == "ascii") ascii = true;
      else if (fmt != "binary_little_endian") throw Error(atLine(src, lineno), "unsupported PLY format '" + fmt + "'");
      seen_format = true;
    } else if (word == "element") {
      std::string name;
      long long n = -1;
      if (!(is >> name >> n) || n < 0) throw Error(atLine(src, lineno), "element line needs a name and a count of zero or more");
      in_vertex = name == "vertex";
      if (in_vertex) {
        vertices = static_cast<std::size_t>(n);
        seen_vertex = true;
      } else if (!seen_vertex && n > 0) {
        // Elements after the vertices are simply not read; before them they would need skipping.
        throw Error(atLine(src, lineno), "element '" + name + "' before 'vertex' is not supported");
      }
    } else if (word == "property" && in_vertex) {
      Property p;
      is >> p.type;
      if (p.type == "list") throw Error(atLine(src, lineno), "list properties in vertices are not supported");
      is >> p.name;
      if (p.size() == 0) throw Error(atLine(src, lineno), "unknown property type '" + p.type + "'");
      props.push_back(p);
    } else if (word == "end_header") {
      break;
    }
  }
  if (!seen_format) throw Error(src, "PLY header has no format line");
  int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, inx = -1, iny = -1, inz = -1, it = -1, stride = 0;
  std::vector<int> offset;
  for (std::size_t i = 0; i < props.size(); ++i) {
    offset.push_back(stride);
    stride += props[i].size();
    const auto& n = props[i].name;
    const int k = static_cast<int>(i);
    if (n == "x") ix = k; else if (n == "y") iy = k; else if (n == "z") iz = k;
    else if (n == "nx") inx = k; else if (n == "ny") iny = k; else if (n == "nz") inz = k;
    else if (n == "red") ir = k; else if (n == "green") ig = k; else if (n == "blue") ib = k;
    else if (n == "t") it = k;
  }
  if (ix < 0 || iy < 0 || iz < 0) throw Error(src, "PLY vertices have no x, y, z properties");
  const bool rgb = ir >= 0 && ig >= 0 && ib >= 0;
  const bool nrm = inx >= 0 && iny >= 0 && inz >= 0;
  // The header's count is checked against what the file can hold before anything is sized by it.
  const auto body_start = in.tellg();
  in.seekg(0, std::ios::end);
  const auto body_bytes = static_cast<std::uintmax_t>(in.tellg() - body_start);
  in.seekg(body_start);
  if (!ascii && vertices > 0 && (stride == 0 || vertices > body_bytes / static_cast<std::uintmax_t>(stride)))
    throw Error(src, "the header lists " + std::to_string(vertices) + " vertices of " + std::to_string(stride) +
                         " bytes, the file holds " + std::to_string(body_bytes) + " bytes after it (truncated)");
  PointCloud cloud;
  // An ASCII vertex takes at least two characters a value.
  cloud.points.reserve(std::min<std::uintmax_t>(vertices, body_bytes / (2 * props.size())));
  std::vector<double> values(props.size());
  std::vector<char> buf(static_cast<std::size_t>(stride));
  const int colour_of[3] = {ir, ig, ib};
  for (std::size_t v = 0; v < vertices; ++v) {
    // Where the vertex is, for errors: its line in an ASCII file, its index in a binary one.
    auto where = [&] { return ascii ? atLine(src, lineno + v + 1) : src + ": vertex " + std::to_string(v); };
    if (ascii) {
      if (!std::getline(in, line)) throw Error(src, "file ends at vertex " + std::to_string(v) + " of " + std::to_string(vertices));
      std::istringstream is(line);
      for (auto& x : values)
        if (!(is >> x)) throw Error(where(), "vertex line has fewer than " + std::to_string(values.size()) + " numbers");
    } else {
      if (!in.read(buf.data(), stride))
        throw Error(src, "file ends at vertex " + std::to_string(v) + " of " + std::to_string(vertices) + " (truncated)");
      for (std::size_t i = 0; i < props.size(); ++i) values[i] = props[i].decode(buf.data() + offset[i]);
    }
    for (std::size_t i = 0; i < props.size(); ++i)
      if (!std::isfinite(values[i])) throw Error(where(), "property '" + props[i].name + "' is not a finite number");
    cloud.points.emplace_back(values[ix], values[iy], values[iz]);
    if (nrm) cloud.normals.emplace_back(values[inx], values[iny], values[inz]);
    if (rgb) {
      std::array<std::uint8_t, 3> c{};
      for (int k = 0; k < 3; ++k) {
        const double x = values[colour_of[k]];
        if (!(x >= 0 && x <= 255)) throw Error(where(), "colour " + std::to_string(x) + " is outside 0..255");
        c[k] = static_cast<std::uint8_t>(std::lround(x));
      }
      cloud.colors.push_back(c);
    }
    if (it >= 0) cloud.times.push_back(values[it]);
  }
  return cloud;
}

}  // namespace mcvio
