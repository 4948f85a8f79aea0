#include "mcvio/io/yaml_node.hpp"

#include <fstream>
#include <sstream>
#include <cmath>

namespace mcvio::yaml {

namespace {

std::size_t lineOf(const YAML::Node& n) { return n.Mark().line >= 0 ? static_cast<std::size_t>(n.Mark().line) + 1 : 0; }

// OpenCV writes "%YAML:1.0", which is not a valid YAML 1.2 directive; blank it, keeping the
// line so that line numbers stay right.
std::string stripOpenCvDirective(std::string text) {
  if (text.rfind("%YAML:", 0) == 0) {
    const auto eol = text.find('\n');
    text.replace(0, eol == std::string::npos ? text.size() : eol, "");
  }
  return text;
}

template <typename T>
const char* typeName() {
  if constexpr (std::is_same_v<T, double>) return "a number";
  else if constexpr (std::is_same_v<T, int>) return "an integer";
  else if constexpr (std::is_same_v<T, bool>) return "true or false";
  else if constexpr (std::is_same_v<T, std::string>) return "a string";
  else if constexpr (std::is_same_v<T, std::vector<double>>) return "a list of numbers";
  else if constexpr (std::is_same_v<T, std::vector<int>>) return "a list of integers";
  else if constexpr (std::is_same_v<T, std::vector<std::string>>) return "a list of strings";
  else return "a value of another type";
}

std::string shown(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a map";
  return "nothing";
}

}  // namespace

YAML::Node loadString(const std::string& text, const std::string& source) {
  try {
    return YAML::Load(stripOpenCvDirective(text));
  } catch (const YAML::Exception& e) {
    throw Error(atLine(source, static_cast<std::size_t>(e.mark.line + 1)), "YAML syntax error: " + e.msg);
  }
}

YAML::Node loadFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string(), "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return loadString(ss.str(), path.string());
}

template <typename T>
T as(const YAML::Node& node, const std::string& where) {
  auto fail = [&] { throw Error(where, std::string("expected ") + typeName<T>() + ", got " + shown(node)); };
  if constexpr (std::is_same_v<T, std::vector<double>> || std::is_same_v<T, std::vector<int>> ||
                std::is_same_v<T, std::vector<std::string>>) {
    if (!node.IsSequence()) fail();
    T out;
    for (const auto& item : node) out.push_back(as<typename T::value_type>(item, where));
    return out;
  } else {
    if (!node.IsScalar()) fail();
    try {
      T v = node.as<T>();
      if constexpr (std::is_same_v<T, double>) {
        if (!std::isfinite(v)) throw Error(where, "value " + node.Scalar() + " is not finite");
      }
      return v;
    } catch (const YAML::Exception&) {
      fail();
    }
  }
  return T{};
}

template double as<double>(const YAML::Node&, const std::string&);
template int as<int>(const YAML::Node&, const std::string&);
template bool as<bool>(const YAML::Node&, const std::string&);
template std::string as<std::string>(const YAML::Node&, const std::string&);
template std::vector<double> as<std::vector<double>>(const YAML::Node&, const std::string&);
template std::vector<int> as<std::vector<int>>(const YAML::Node&, const std::string&);
template std::vector<std::string> as<std::vector<std::string>>(const YAML::Node&, const std::string&);

std::vector<double> matrixValues(const YAML::Node& node, int rows, int cols, const std::string& where) {
  std::vector<double> v;
  if (node.IsMap()) {
    // EuRoC {rows, cols, data} and OpenCV !!opencv-matrix {rows, cols, dt, data}.
    if (!node["data"]) throw Error(where, "matrix map has no 'data'");
    if (node["rows"] && as<int>(node["rows"], where) != rows)
      throw Error(where, "expected " + std::to_string(rows) + " rows");
    if (node["cols"] && as<int>(node["cols"], where) != cols)
      throw Error(where, "expected " + std::to_string(cols) + " columns");
    v = as<std::vector<double>>(node["data"], where);
  } else if (node.IsSequence() && node.size() > 0 && node[0].IsSequence()) {
    for (const auto& row : node) {
      const auto r = as<std::vector<double>>(row, where);
      if (static_cast<int>(r.size()) != cols)
        throw Error(where, "matrix row has " + std::to_string(r.size()) + " values, expected " + std::to_string(cols));
      v.insert(v.end(), r.begin(), r.end());
    }
  } else {
    v = as<std::vector<double>>(node, where);
  }
  if (static_cast<int>(v.size()) != rows * cols)
    throw Error(where, "matrix has " + std::to_string(v.size()) + " values, expected " + std::to_string(rows) + "x" +
                           std::to_string(cols));
  return v;
}

Map::Map(const YAML::Node& node, std::string file, std::string path)
    : node_(node), file_(std::move(file)), path_(std::move(path)) {
  if (!node_.IsMap()) throw Error(atKey(file_, path_.empty() ? "(root)" : path_, lineOf(node_)), "expected a map of keys");
}

bool Map::has(const std::string& key) const { return static_cast<bool>(node_[key]); }

std::string Map::where(const std::string& key) const {
  for (const auto& kv : node_)
    if (kv.first.Scalar() == key) return atKey(file_, keyPath(key), lineOf(kv.first));
  return atKey(file_, keyPath(key), lineOf(node_));
}

std::vector<std::string> Map::keys() const {
  std::vector<std::string> k;
  for (const auto& kv : node_) k.push_back(kv.first.Scalar());
  return k;
}

YAML::Node Map::node(const std::string& key) {
  used_.insert(key);
  const YAML::Node n = node_[key];
  if (!n || n.IsNull()) throw Error(where(key), "missing required key");
  return n;
}

template <typename T>
T Map::get(const std::string& key) {
  return as<T>(node(key), where(key));
}

template <typename T>
T Map::get(const std::string& key, const T& fallback) {
  used_.insert(key);
  const YAML::Node n = node_[key];
  if (!n || n.IsNull()) return fallback;
  return as<T>(n, where(key));
}

#define MCVIO_MAP_GET(T)                                 \
  template T Map::get<T>(const std::string&);            \
  template T Map::get<T>(const std::string&, const T&);
MCVIO_MAP_GET(double)
MCVIO_MAP_GET(int)
MCVIO_MAP_GET(bool)
MCVIO_MAP_GET(std::string)
MCVIO_MAP_GET(std::vector<double>)
MCVIO_MAP_GET(std::vector<int>)
MCVIO_MAP_GET(std::vector<std::string>)
#undef MCVIO_MAP_GET

Map Map::map(const std::string& key) { return Map(node(key), file_, keyPath(key)); }

Pose Map::transform(const std::string& key) {
  const auto v = matrixValues(node(key), 4, 4, where(key));
  Mat4 T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = v[4 * r + c];
  const Mat3 R = T.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Mat3::Identity()).norm() > 1e-3 || R.determinant() < 0)
    throw Error(where(key), "rotation block is not a rotation (R^T R != I or det < 0)");
  if ((T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9) throw Error(where(key), "last row must be [0 0 0 1]");
  return Pose::fromMatrix(T);
}

Mat3 Map::matrix3(const std::string& key) {
  const auto v = matrixValues(node(key), 3, 3, where(key));
  Mat3 m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = v[3 * r + c];
  return m;
}

Vec3 Map::vector3(const std::string& key) {
  const auto v = matrixValues(node(key), 3, 1, where(key));
  return Vec3(v[0], v[1], v[2]);
}

void Map::finish() const {
  for (const auto& kv : node_) {
    const std::string k = kv.first.Scalar();
    if (!used_.count(k)) {
      std::string known;
      for (const auto& u : used_) known += (known.empty() ? "" : ", ") + u;
      throw Error(atKey(file_, keyPath(k), lineOf(kv.first)), "unknown key (known here: " + known + ")");
    }
  }
}

}  // namespace mcvio::yaml
