#include "mcvio/sim/scenario.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "mcvio/core/error.hpp"
#include "mcvio/io/config_parse.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/yaml_node.hpp"

namespace fs = std::filesystem;

namespace mcvio::sim {

namespace {

struct BuiltinScenario {
  const char* name;
  const char* text;
};
// Generated at configure time from share/scenarios/*.yaml.
#include "builtin_scenarios.inc"

// Every number a scenario gives is held to a range that a simulated rig can mean: what lies
// outside would overflow the nanosecond clock, produce NaN pixels, or size a scene or a map
// beyond memory (found by fuzz/fuzz_scenario.cpp's sweep of extreme values).
std::string shownNumber(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
void inRange(const yaml::Map& m, const std::string& key, double v, double lo, double hi, bool lo_open = false) {
  if (v < lo || v > hi || (lo_open && v == lo))
    throw Error(m.where(key), "must be in " + std::string(lo_open ? "(" : "[") + shownNumber(lo) + ", " + shownNumber(hi) + "], got " +
                                  shownNumber(v));
}
void inRange(const yaml::Map& m, const std::string& key, const Vec3& v, double lo, double hi, bool lo_open = false) {
  for (int i = 0; i < 3; ++i) inRange(m, key, v[i], lo, hi, lo_open);
}

Vec3 vec3(yaml::Map& m, const std::string& key, const Vec3& fallback) {
  if (!m.has(key)) {
    m.ignore(key);
    return fallback;
  }
  const auto v = m.get<std::vector<double>>(key);
  if (v.size() != 3) throw Error(m.where(key), "expected 3 numbers");
  return Vec3(v[0], v[1], v[2]);
}

}  // namespace

std::vector<std::string> builtinScenarioNames() {
  std::vector<std::string> names;
  for (const auto& s : kBuiltinScenarios) names.emplace_back(s.name);
  return names;
}

std::optional<std::string> builtinScenarioText(const std::string& name) {
  for (const auto& s : kBuiltinScenarios)
    if (name == s.name) return std::string(s.text);
  return std::nullopt;
}

fs::path resolveDataPath(const std::string& path, const fs::path& base_dir) {
  const std::string prefix = "data:";
  if (path.rfind(prefix, 0) != 0) {
    const fs::path p(path);
    return p.is_relative() && !base_dir.empty() ? base_dir / p : p;
  }
  const std::string rel = path.substr(prefix.size());
  std::vector<fs::path> roots;
  if (const char* env = std::getenv("MCVIO_DATA"); env && *env) roots.emplace_back(env);
  roots.emplace_back("../shared/data");
#ifdef MCVIO_DEFAULT_DATA_DIR
  roots.emplace_back(MCVIO_DEFAULT_DATA_DIR);
#endif
  for (const auto& r : roots)
    if (fs::exists(r / rel)) return r / rel;
  throw Error(path, "not found in $MCVIO_DATA, ../shared/data or the source tree's ../shared/data; set MCVIO_DATA");
}

Scenario parseScenario(const std::string& text, const std::string& source, const fs::path& base_dir) {
  Scenario sc;
  sc.text = text;
  sc.base_dir = base_dir;
  yaml::Map root(yaml::loadString(text, source), source, "");
  sc.name = root.get<std::string>("name");
  sc.description = root.get<std::string>("description", "");
  while (!sc.description.empty() && std::isspace(static_cast<unsigned char>(sc.description.back()))) sc.description.pop_back();
  sc.duration_s = root.get<double>("duration_s");
  inRange(root, "duration_s", sc.duration_s, 0, 86400, true);
  sc.seed = static_cast<std::uint64_t>(root.get<int>("seed", 1));

  {
    yaml::Map m = root.map("scene");
    sc.scene.type = m.get<std::string>("type");
    sc.scene.size = vec3(m, "size", sc.scene.size);
    sc.scene.center = vec3(m, "center", sc.scene.center);
    sc.scene.fit_to_trajectory = m.get("fit_to_trajectory", sc.scene.fit_to_trajectory);
    sc.scene.margin = m.get("margin", sc.scene.margin);
    sc.scene.boxes = m.get("boxes", sc.scene.boxes);
    sc.scene.textureless_fraction = m.get("textureless_fraction", sc.scene.textureless_fraction);
    sc.scene.texture_size = m.get("texture_size", sc.scene.texture_size);
    sc.scene.texel_m = m.get("texel_m", sc.scene.texel_m);
    for (const auto& f : m.get<std::vector<std::string>>("texture_files", {})) {
      const fs::path p = resolveDataPath(f, base_dir);
      try {
        sc.scene.texture_images.push_back(readImageGray(p));
      } catch (const Error& e) {
        throw Error(m.where("texture_files"), e.what());
      }
    }
    m.finish();
    const std::vector<std::string> known = {"room", "corridor", "room-corridor", "hall", "yard"};
    if (std::find(known.begin(), known.end(), sc.scene.type) == known.end())
      throw Error(m.where("type"), "unknown scene '" + sc.scene.type + "' (room, corridor, room-corridor, hall, yard)");
    if (sc.scene.texture_size < 16 || sc.scene.texture_size > 4096 || (sc.scene.texture_size & (sc.scene.texture_size - 1)))
      throw Error(m.where("texture_size"), "must be a power of two from 16 to 4096");
    inRange(m, "size", sc.scene.size, 0, 1000, true);
    inRange(m, "center", sc.scene.center, -1e4, 1e4);
    inRange(m, "margin", sc.scene.margin, 0, 100);
    inRange(m, "boxes", sc.scene.boxes, 0, 1000);
    inRange(m, "textureless_fraction", sc.scene.textureless_fraction, 0, 1);
    inRange(m, "texel_m", sc.scene.texel_m, 0, 1, true);
  }
  {
    yaml::Map m = root.map("trajectory");
    auto& t = sc.trajectory;
    t.type = m.get<std::string>("type");
    t.center = vec3(m, "center", t.center);
    t.size = vec3(m, "size", t.size);
    t.speed = m.get("speed", t.speed);
    t.corner_radius = m.get("corner_radius", t.corner_radius);
    t.file = m.get<std::string>("file", "");
    t.start_offset_s = m.get("start_offset_s", t.start_offset_s);
    t.knot_spacing_s = m.get("knot_spacing_s", t.knot_spacing_s);
    m.finish();
    const std::vector<std::string> known = {"figure-eight", "handheld", "ground-robot", "replay"};
    if (std::find(known.begin(), known.end(), t.type) == known.end())
      throw Error(m.where("type"), "unknown trajectory '" + t.type + "' (figure-eight, handheld, ground-robot, replay)");
    if (t.type == "replay" && t.file.empty()) throw Error(m.where("file"), "a replayed trajectory needs a file");
    inRange(m, "center", t.center, -1e4, 1e4);
    inRange(m, "size", t.size, 0, 1000);
    inRange(m, "speed", t.speed, 0, 100, true);
    inRange(m, "corner_radius", t.corner_radius, 0, 1000);
    inRange(m, "start_offset_s", t.start_offset_s, 0, 1e6);
    inRange(m, "knot_spacing_s", t.knot_spacing_s, 0.001, 10);
  }
  {
    const YAML::Node cams = root.node("cameras");
    if (!cams.IsSequence() || cams.size() == 0) throw Error(root.where("cameras"), "expected a non-empty list of cameras");
    for (std::size_t i = 0; i < cams.size(); ++i) {
      CameraConfig c = parseCameraConfig(yaml::Map(cams[i], source, "cameras[" + std::to_string(i) + "]"), i);
      const std::string key = "cameras[" + std::to_string(i) + "]";
      if (!(c.rate_hz >= 0.1 && c.rate_hz <= 1000))
        throw Error(atKey(source, key + ".rate_hz"), "a simulated camera needs a rate in [0.1, 1000] Hz, got " + shownNumber(c.rate_hz));
      if (c.width > 8192 || c.height > 8192)
        throw Error(atKey(source, key + ".resolution"), "a simulated camera has at most 8192 x 8192 pixels");
      sc.cameras.push_back(std::move(c));
    }
  }
  {
    yaml::Map m = root.map("imu");
    parseImuConfig(m, sc.imu);
    sc.imu_synth.rate_hz = sc.imu.rate_hz;
    sc.imu_synth.noise = m.get("noise", true);
    sc.imu_synth.initial_gyro_bias = vec3(m, "initial_gyro_bias", Vec3(0.002, -0.003, 0.001));
    sc.imu_synth.initial_accel_bias = vec3(m, "initial_accel_bias", Vec3(0.02, -0.01, 0.03));
    sc.imu_source = m.get<std::string>("source", "synthetic");
    sc.real_imu_file = m.get<std::string>("file", "");
    m.finish();
    if (sc.imu_source != "synthetic" && sc.imu_source != "real") throw Error(m.where("source"), "must be synthetic or real");
    if (sc.imu_source == "real" && sc.real_imu_file.empty()) throw Error(m.where("file"), "a real IMU needs its data.csv");
    if (sc.imu_source == "real" && sc.trajectory.type != "replay")
      throw Error(m.where("source"), "a real IMU needs the matching ground truth: trajectory.type must be replay");
    inRange(m, "rate_hz", sc.imu.rate_hz, 1, 10000);
    inRange(m, "initial_gyro_bias", sc.imu_synth.initial_gyro_bias, -1, 1);
    inRange(m, "initial_accel_bias", sc.imu_synth.initial_accel_bias, -10, 10);
  }
  if (root.has("rendering")) {
    yaml::Map m = root.map("rendering");
    auto& r = sc.render;
    r.noise_std = m.get("noise_std", r.noise_std);
    r.vignetting = m.get("vignetting", r.vignetting);
    r.exposure_variation = m.get("exposure_variation", r.exposure_variation);
    r.motion_blur_samples = m.get("motion_blur_samples", r.motion_blur_samples);
    r.exposure_time_s = m.get("exposure_time_s", r.exposure_time_s);
    r.sky = static_cast<float>(m.get("sky", static_cast<double>(r.sky)));
    m.finish();
    inRange(m, "motion_blur_samples", r.motion_blur_samples, 1, 64);
    inRange(m, "noise_std", r.noise_std, 0, 255);
    inRange(m, "vignetting", r.vignetting, 0, 1);
    inRange(m, "exposure_variation", r.exposure_variation, 0, 1);
    inRange(m, "exposure_time_s", r.exposure_time_s, 0, 1);
    inRange(m, "sky", r.sky, 0, 1);
  } else {
    root.ignore("rendering");
  }
  if (root.has("output")) {
    yaml::Map m = root.map("output");
    sc.write_depth = m.get("depth", sc.write_depth);
    sc.map_density = m.get("map_density", sc.map_density);
    m.finish();
    inRange(m, "map_density", sc.map_density, 0, 10000, true);
  } else {
    root.ignore("output");
  }
  root.finish();
  // The rig must be one mcvio accepts (positive noise densities, say; `imu.noise: false` is
  // how a scenario turns the noise off), or `mcvio run` would refuse the dataset written.
  Config rig = scenarioConfig(sc);
  rig.source = source;
  rig.validate();
  return sc;
}

Scenario loadScenario(const std::string& name_or_file) {
  if (auto text = builtinScenarioText(name_or_file)) return parseScenario(*text, "scenario '" + name_or_file + "'", fs::current_path());
  const fs::path p(name_or_file);
  if (!fs::exists(p)) {
    std::string names;
    for (const auto& n : builtinScenarioNames()) names += (names.empty() ? "" : ", ") + n;
    throw Error(name_or_file, "neither a built-in scenario (" + names + ") nor a file");
  }
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return parseScenario(ss.str(), p.string(), p.parent_path());
}

Config scenarioConfig(const Scenario& sc) {
  Config cfg;
  cfg.cameras = sc.cameras;
  cfg.imu = sc.imu;
  cfg.source = "scenario '" + sc.name + "'";
  // The synthesized IMU's accelerometer bias as its datasheet would state it: its turn-on
  // value and how far its random walk takes it over the sequence (a real IMU, replayed,
  // keeps the default, its real bias unknown).
  if (sc.imu_source == "synthetic")
    cfg.initializer.accel_bias_sigma =
        std::hypot(sc.imu_synth.initial_accel_bias.norm(), sc.imu.accel_random_walk * std::sqrt(sc.duration_s));
  return cfg;
}

}  // namespace mcvio::sim
