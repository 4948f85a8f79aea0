#pragma once
// Strict reading of YAML maps: every key read is remembered, finish() rejects the rest, and
// each failure names the file, the key path and the line.
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "mcvio/core/error.hpp"
#include "mcvio/core/geometry.hpp"

namespace mcvio::yaml {

/// Loads a YAML file; OpenCV FileStorage's "%YAML:1.0" first line is accepted. Syntax errors
/// become mcvio::Error with file and line.
YAML::Node loadFile(const std::filesystem::path& path);
YAML::Node loadString(const std::string& text, const std::string& source);

class Map {
 public:
  /// `path` is the key path of this map for messages ("" at the root, "cameras[0]").
  Map(const YAML::Node& node, std::string file, std::string path);

  bool has(const std::string& key) const;
  template <typename T>
  T get(const std::string& key);  ///< required
  template <typename T>
  T get(const std::string& key, const T& fallback);  ///< optional
  /// Required child map.
  Map map(const std::string& key);
  /// Raw child node (marked as read); required.
  YAML::Node node(const std::string& key);
  /// A 4x4 transform given as nested rows, 16 numbers, or {rows, cols, data} (EuRoC, OpenCV).
  Pose transform(const std::string& key);
  Mat3 matrix3(const std::string& key);
  Vec3 vector3(const std::string& key);
  /// Marks a key as known without reading it (foreign formats' keys mcvio does not use).
  void ignore(const std::string& key) { used_.insert(key); }
  /// Throws on the first key that was not read: "unknown key".
  void finish() const;

  std::string where(const std::string& key) const;
  std::string keyPath(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  const std::string& file() const { return file_; }
  const YAML::Node& raw() const { return node_; }
  std::vector<std::string> keys() const;

 private:
  YAML::Node node_;
  std::string file_, path_;
  std::set<std::string> used_;
};

/// Converts a node to T, or throws an Error naming `where` and the expected type.
template <typename T>
T as(const YAML::Node& node, const std::string& where);

/// Rows x cols matrix from nested lists, a flat list, or a {rows, cols, data} map.
std::vector<double> matrixValues(const YAML::Node& node, int rows, int cols, const std::string& where);

}  // namespace mcvio::yaml
