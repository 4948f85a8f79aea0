#include "mcvio/io/calibration_import.hpp"

#include "mcvio/io/euroc_reader.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "mcvio/core/error.hpp"
#include "mcvio/io/yaml_node.hpp"

namespace fs = std::filesystem;

namespace mcvio {

std::string_view calibrationFormatName(CalibrationFormat f) {
  switch (f) {
    case CalibrationFormat::Mcvio: return "mcvio";
    case CalibrationFormat::EurocDataset: return "euroc";
    case CalibrationFormat::Kalibr: return "kalibr";
    case CalibrationFormat::Basalt: return "basalt";
    case CalibrationFormat::Vins: return "vins";
  }
  return "unknown";
}

std::optional<CalibrationFormat> parseCalibrationFormat(std::string_view name) {
  for (auto f : {CalibrationFormat::Mcvio, CalibrationFormat::EurocDataset, CalibrationFormat::Kalibr,
                 CalibrationFormat::Basalt, CalibrationFormat::Vins})
    if (calibrationFormatName(f) == name) return f;
  if (name == "mcvio-yaml" || name == "yaml") return CalibrationFormat::Mcvio;
  if (name == "asl") return CalibrationFormat::EurocDataset;
  if (name == "vins-mono" || name == "vins-fusion" || name == "camodocal") return CalibrationFormat::Vins;
  return std::nullopt;
}

namespace {

fs::path mav0Of(const fs::path& dir) { return fs::exists(dir / "mav0") ? dir / "mav0" : dir; }

// K of a name "camK" (K a number), else -1.
int camIndex(const std::string& name) {
  if (name.size() < 4 || name.compare(0, 3, "cam") != 0 || name.size() > 12) return -1;
  for (std::size_t i = 3; i < name.size(); ++i)
    if (name[i] < '0' || name[i] > '9') return -1;
  return std::stoi(name.substr(3));
}

// Camera folders camK/ (K a number) in index order.
std::vector<std::pair<int, fs::path>> cameraFolders(const fs::path& mav0) {
  std::vector<std::pair<int, fs::path>> out;
  for (const auto& e : fs::directory_iterator(mav0)) {
    const int k = camIndex(e.path().filename().string());
    if (e.is_directory() && k >= 0) out.emplace_back(k, e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// camK keys of a Kalibr camchain, in index order.
std::vector<std::string> camKeys(const YAML::Node& root) {
  std::vector<std::pair<int, std::string>> keys;
  for (const auto& kv : root) {
    const std::string k = kv.first.Scalar();
    if (const int i = camIndex(k); i >= 0) keys.emplace_back(i, k);
  }
  std::sort(keys.begin(), keys.end());
  std::vector<std::string> out;
  for (auto& k : keys) out.push_back(k.second);
  return out;
}

void finalize(Config& cfg, const std::string& source) {
  cfg.source = source;
  cfg.validate();
}

}  // namespace

CalibrationFormat detectCalibrationFormat(const fs::path& path) {
  if (fs::is_directory(path)) return CalibrationFormat::EurocDataset;
  if (!fs::exists(path)) throw Error(path.string(), "file not found");
  if (path.extension() == ".json") return CalibrationFormat::Basalt;
  const YAML::Node root = yaml::loadFile(path);
  if (!root.IsMap()) throw Error(path.string(), "not a calibration file (expected a YAML map)");
  if (root["cameras"]) return CalibrationFormat::Mcvio;
  if (root["cam0"] && root["cam0"].IsMap()) return CalibrationFormat::Kalibr;
  if (root["model_type"] || root["cam0_calib"] || root["num_of_cam"] || root["imu_topic"]) return CalibrationFormat::Vins;
  if (root["sensor_type"]) return CalibrationFormat::EurocDataset;
  // Options alone, as if they would be laid over the dataset's calibration: say how to do that.
  if (root["frontend"] || root["estimator"] || root["initializer"] || root["imu"])
    throw Error(path.string(),
                "an mcvio config needs its rig (a 'cameras' list and an 'imu' block); to change a few "
                "options of a dataset's own config, leave --config out and pass --set KEY=VALUE");
  throw Error(path.string(), "cannot tell the calibration format (mcvio, kalibr, basalt, vins); pass --from");
}

// ---- EuRoC sensor.yaml ---------------------------------------------------------------------

Config importEurocDataset(const fs::path& dir) {
  const fs::path mav0 = mav0Of(dir);
  if (!fs::is_directory(mav0)) throw Error(dir.string(), "not a dataset folder");
  if (!fs::exists(mav0 / "imu0"))
    throw Error(dir.string(), "not a dataset: no mcvio.yaml, and no mav0/imu0 (EuRoC's ASL layout: mav0/imu0, mav0/cam0, ...)");
  Config cfg;
  const fs::path imu_yaml = mav0 / "imu0" / "sensor.yaml";
  if (!fs::exists(imu_yaml)) throw Error(imu_yaml.string(), "missing: an EuRoC dataset needs imu0/sensor.yaml");
  Pose T_body_imu;
  {
    yaml::Map m(yaml::loadFile(imu_yaml), imu_yaml.string(), "");
    T_body_imu = m.has("T_BS") ? m.transform("T_BS") : Pose();
    cfg.imu.rate_hz = m.get<double>("rate_hz");
    cfg.imu.gyro_noise_density = m.get<double>("gyroscope_noise_density");
    cfg.imu.gyro_random_walk = m.get<double>("gyroscope_random_walk");
    cfg.imu.accel_noise_density = m.get<double>("accelerometer_noise_density");
    cfg.imu.accel_random_walk = m.get<double>("accelerometer_random_walk");
  }
  // mcvio's body frame is the IMU frame: T_imu_cam = T_B_imu^-1 T_B_cam.
  const Pose T_imu_body = T_body_imu.inverse();
  for (const auto& [index, folder] : cameraFolders(mav0)) {
    const fs::path yaml_path = folder / "sensor.yaml";
    if (!fs::exists(yaml_path)) {
      // A camera with images but no calibration is left out; say so rather than run on
      // fewer cameras than the user thinks.
      if (fs::exists(folder / "data.csv"))
        spdlog::warn("{}: no sensor.yaml beside its data.csv: camera {} not used", folder.string(), folder.filename().string());
      continue;
    }
    yaml::Map m(yaml::loadFile(yaml_path), yaml_path.string(), "");
    CameraConfig c;
    c.name = folder.filename().string();
    c.folder = c.name;
    c.T_body_cam = T_imu_body * m.transform("T_BS");
    c.rate_hz = m.get<double>("rate_hz", 0.0);
    const auto res = m.get<std::vector<int>>("resolution");
    if (res.size() != 2) throw Error(m.where("resolution"), "expected [width, height]");
    c.width = res[0];
    c.height = res[1];
    const auto model = m.get<std::string>("camera_model", "pinhole");
    const auto dist_model = m.get<std::string>("distortion_model", "radial-tangential");
    c.intrinsics = m.get<std::vector<double>>("intrinsics");
    c.distortion = m.get<std::vector<double>>("distortion_coefficients", {});
    if (model == "pinhole" && (dist_model == "radial-tangential" || dist_model == "radtan" || dist_model == "none")) {
      c.model = CameraModelType::PinholeRadtan;
    } else if (model == "pinhole" && (dist_model == "equidistant" || dist_model == "fisheye")) {
      c.model = CameraModelType::KannalaBrandt;
    } else {
      throw Error(m.where("camera_model"), "unsupported camera '" + model + "' with distortion '" + dist_model + "'");
    }
    cfg.cameras.push_back(std::move(c));
  }
  if (cfg.cameras.empty()) throw Error(mav0.string(), "no camK/sensor.yaml found");
  finalize(cfg, mav0.string());
  return cfg;
}

// ---- Kalibr --------------------------------------------------------------------------------

Config importKalibr(const fs::path& camchain, const std::optional<fs::path>& imu) {
  const YAML::Node root = yaml::loadFile(camchain);
  if (!root.IsMap()) throw Error(camchain.string(), "expected a Kalibr camchain (map of camK)");
  Config cfg;
  for (const auto& key : camKeys(root)) {
    yaml::Map m(root[key], camchain.string(), key);
    CameraConfig c;
    c.name = key;
    c.folder = key;
    if (m.has("T_cam_imu")) {
      c.T_body_cam = m.transform("T_cam_imu").inverse();
    } else if (m.has("T_imu_cam")) {
      c.T_body_cam = m.transform("T_imu_cam");  // OpenVINS' variant of the file
    } else {
      throw Error(m.where("T_cam_imu"), "missing camera-IMU extrinsics (T_cam_imu)");
    }
    const auto model = m.get<std::string>("camera_model");
    const auto in = m.get<std::vector<double>>("intrinsics");
    const auto dmodel = m.get<std::string>("distortion_model", "none");
    const auto dist = m.get<std::vector<double>>("distortion_coeffs", {});
    const auto res = m.get<std::vector<int>>("resolution");
    if (res.size() != 2) throw Error(m.where("resolution"), "expected [width, height]");
    c.width = res[0];
    c.height = res[1];
    c.time_offset_s = m.get<double>("timeshift_cam_imu", 0.0);
    c.topic = m.get<std::string>("rostopic", "");
    auto needIn = [&](std::size_t n) {
      if (in.size() != n)
        throw Error(m.where("intrinsics"), "camera model '" + model + "' needs " + std::to_string(n) + " intrinsics");
    };
    if (model == "pinhole") {
      needIn(4);
      c.intrinsics = in;
      if (dmodel == "radtan" || dmodel == "none") {
        c.model = CameraModelType::PinholeRadtan;
      } else if (dmodel == "equidistant" || dmodel == "equi" || dmodel == "fisheye") {
        c.model = CameraModelType::KannalaBrandt;
      } else {
        throw Error(m.where("distortion_model"), "unsupported distortion model '" + dmodel + "' for pinhole");
      }
      c.distortion = dist;
    } else if (model == "omni") {
      needIn(5);  // [xi fu fv pu pv]
      if (dmodel != "radtan" && dmodel != "none")
        throw Error(m.where("distortion_model"), "omni supports radtan distortion only");
      c.model = CameraModelType::Mei;
      c.intrinsics = in;
      c.distortion = dist;
    } else if (model == "ds") {
      needIn(6);  // [xi alpha fu fv pu pv]
      c.model = CameraModelType::DoubleSphere;
      c.intrinsics = {in[2], in[3], in[4], in[5], in[0], in[1]};
    } else if (model == "eucm") {
      needIn(6);  // [alpha beta fu fv pu pv]
      c.model = CameraModelType::Eucm;
      c.intrinsics = {in[2], in[3], in[4], in[5], in[0], in[1]};
    } else {
      throw Error(m.where("camera_model"), "unsupported Kalibr camera model '" + model + "'");
    }
    cfg.cameras.push_back(std::move(c));
  }
  if (cfg.cameras.empty()) throw Error(camchain.string(), "no camK entries found");
  if (!imu) throw Error(camchain.string(), "a Kalibr camchain has no IMU noise densities: give the imu YAML too (--imu)");
  const YAML::Node iroot = yaml::loadFile(*imu);
  if (!iroot.IsMap() || !iroot["imu0"]) throw Error(imu->string(), "expected an 'imu0' entry");
  yaml::Map m(iroot["imu0"], imu->string(), "imu0");
  cfg.imu.accel_noise_density = m.get<double>("accelerometer_noise_density");
  cfg.imu.accel_random_walk = m.get<double>("accelerometer_random_walk");
  cfg.imu.gyro_noise_density = m.get<double>("gyroscope_noise_density");
  cfg.imu.gyro_random_walk = m.get<double>("gyroscope_random_walk");
  cfg.imu.rate_hz = m.get<double>("update_rate");
  cfg.imu.topic = m.get<std::string>("rostopic", "");
  finalize(cfg, camchain.string());
  return cfg;
}

// ---- basalt --------------------------------------------------------------------------------

namespace {

// A JSON value with the path that led to it, so that a missing key or a wrong type is named
// ("value0.intrinsics[0].intrinsics.fx") instead of reported as nlohmann's bare message.
struct JsonAt {
  const nlohmann::json& v;
  std::string path;
  const std::string& file;

  JsonAt at(const std::string& k) const {
    const std::string p = path.empty() ? k : path + "." + k;
    if (!v.is_object() || !v.contains(k)) throw Error(atKey(file, p), "missing key");
    return {v.at(k), p, file};
  }
  JsonAt at(std::size_t i) const {
    const std::string p = path + "[" + std::to_string(i) + "]";
    if (!v.is_array() || i >= v.size()) throw Error(atKey(file, p), "missing (the list is too short)");
    return {v.at(i), p, file};
  }
  std::size_t size() const {
    if (!v.is_array()) throw Error(atKey(file, path), std::string("expected a list, got ") + v.type_name());
    return v.size();
  }
  double number() const {
    if (!v.is_number()) throw Error(atKey(file, path), std::string("expected a number, got ") + v.type_name() + " " + v.dump());
    return v.get<double>();
  }
  int integer() const {
    if (!v.is_number_integer()) throw Error(atKey(file, path), std::string("expected an integer, got ") + v.dump());
    return v.get<int>();
  }
  std::string text() const {
    if (!v.is_string()) throw Error(atKey(file, path), std::string("expected a string, got ") + v.dump());
    return v.get<std::string>();
  }
};

}  // namespace

Config importBasalt(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string(), "cannot open file");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw Error(path.string(), std::string("JSON syntax error: ") + e.what());
  }
  const std::string src = path.string();
  const JsonAt v = JsonAt{j, "", src}.at("value0");
  const JsonAt extr = v.at("T_imu_cam"), intr = v.at("intrinsics"), res = v.at("resolution");
  if (extr.size() != intr.size() || res.size() != intr.size())
    throw Error(atKey(src, "value0"), "T_imu_cam, intrinsics and resolution list different numbers of cameras");
  Config cfg;
  for (std::size_t i = 0; i < intr.size(); ++i) {
    CameraConfig c;
    c.name = c.folder = "cam" + std::to_string(i);
    const JsonAt e = extr.at(i);
    auto n = [&](const JsonAt& o, const char* k) { return o.at(k).number(); };
    const Quat q(n(e, "qw"), n(e, "qx"), n(e, "qy"), n(e, "qz"));
    // A unit quaternion, as basalt writes it; another norm is a wrong or edited file, not rounding.
    if (std::abs(q.norm() - 1.0) > 1e-3)
      throw Error(atKey(src, e.path), fmt::format("quaternion norm {:.6f} is not 1", q.norm()));
    c.T_body_cam = Pose(q, Vec3(n(e, "px"), n(e, "py"), n(e, "pz")));
    c.width = res.at(i).at(0).integer();
    c.height = res.at(i).at(1).integer();
    const JsonAt cam = intr.at(i);
    const std::string type = cam.at("camera_type").text();
    const JsonAt p = cam.at("intrinsics");
    auto g = [&](const char* k) { return n(p, k); };
    if (type == "ds") {
      c.model = CameraModelType::DoubleSphere;
      c.intrinsics = {g("fx"), g("fy"), g("cx"), g("cy"), g("xi"), g("alpha")};
    } else if (type == "eucm") {
      c.model = CameraModelType::Eucm;
      c.intrinsics = {g("fx"), g("fy"), g("cx"), g("cy"), g("alpha"), g("beta")};
    } else if (type == "kb4") {
      c.model = CameraModelType::KannalaBrandt;
      c.intrinsics = {g("fx"), g("fy"), g("cx"), g("cy")};
      c.distortion = {g("k1"), g("k2"), g("k3"), g("k4")};
    } else if (type == "pinhole") {
      c.model = CameraModelType::PinholeRadtan;
      c.intrinsics = {g("fx"), g("fy"), g("cx"), g("cy")};
    } else {
      throw Error(atKey(src, cam.path + ".camera_type"), "unsupported basalt camera type '" + type + "'");
    }
    c.time_offset_s = v.v.contains("cam_time_offset_ns") ? v.at("cam_time_offset_ns").number() * 1e-9 : 0.0;
    cfg.cameras.push_back(std::move(c));
  }
  // basalt stores continuous-time noise densities (it multiplies by sqrt(rate) itself).
  auto first = [&](const char* k) { return v.at(k).at(0).number(); };
  cfg.imu.rate_hz = v.at("imu_update_rate").number();
  cfg.imu.accel_noise_density = first("accel_noise_std");
  cfg.imu.gyro_noise_density = first("gyro_noise_std");
  cfg.imu.accel_random_walk = first("accel_bias_std");
  cfg.imu.gyro_random_walk = first("gyro_bias_std");
  finalize(cfg, src);
  return cfg;
}

// ---- VINS / camodocal ----------------------------------------------------------------------

namespace {

// A camodocal camera description (its own file, or inline in a VINS-Mono config).
void readCamodocal(yaml::Map& m, CameraConfig& c) {
  const auto type = m.get<std::string>("model_type");
  c.width = m.get<int>("image_width");
  c.height = m.get<int>("image_height");
  if (type == "PINHOLE") {
    c.model = CameraModelType::PinholeRadtan;
    yaml::Map d = m.map("distortion_parameters");
    c.distortion = {d.get<double>("k1"), d.get<double>("k2"), d.get<double>("p1"), d.get<double>("p2")};
    yaml::Map p = m.map("projection_parameters");
    c.intrinsics = {p.get<double>("fx"), p.get<double>("fy"), p.get<double>("cx"), p.get<double>("cy")};
  } else if (type == "KANNALA_BRANDT") {
    // camodocal's k2..k5 are the k1..k4 of Kalibr/OpenCV; mu, mv, u0, v0 are fx, fy, cx, cy.
    c.model = CameraModelType::KannalaBrandt;
    yaml::Map p = m.map("projection_parameters");
    c.distortion = {p.get<double>("k2"), p.get<double>("k3"), p.get<double>("k4"), p.get<double>("k5")};
    c.intrinsics = {p.get<double>("mu"), p.get<double>("mv"), p.get<double>("u0"), p.get<double>("v0")};
  } else if (type == "MEI") {
    c.model = CameraModelType::Mei;
    yaml::Map x = m.map("mirror_parameters");
    yaml::Map d = m.map("distortion_parameters");
    yaml::Map p = m.map("projection_parameters");
    c.intrinsics = {x.get<double>("xi"), p.get<double>("gamma1"), p.get<double>("gamma2"), p.get<double>("u0"),
                    p.get<double>("v0")};
    c.distortion = {d.get<double>("k1"), d.get<double>("k2"), d.get<double>("p1"), d.get<double>("p2")};
  } else {
    throw Error(m.where("model_type"), "unsupported camodocal model '" + type + "' (PINHOLE, KANNALA_BRANDT, MEI)");
  }
}

}  // namespace

Config importVins(const fs::path& path) {
  yaml::Map m(yaml::loadFile(path), path.string(), "");
  Config cfg;
  if (m.has("model_type")) {
    // VINS-Mono: one camera inline; extrinsicRotation/Translation are R, p of camera in IMU.
    CameraConfig c;
    c.name = c.folder = "cam0";
    readCamodocal(m, c);
    c.T_body_cam = Pose(so3::orthonormalize(m.matrix3("extrinsicRotation")), m.vector3("extrinsicTranslation"));
    c.topic = m.get<std::string>("image_topic", "");
    c.time_offset_s = m.get<double>("td", 0.0);
    cfg.cameras.push_back(std::move(c));
  } else {
    // VINS-Fusion / MCVIO: num_of_cam cameras, camK_calib files relative to this config.
    int n = m.get<int>("num_of_cam", 0);
    if (n <= 0) {
      while (m.has("cam" + std::to_string(n) + "_calib")) ++n;
    }
    if (n <= 0) throw Error(m.where("num_of_cam"), "no cameras (num_of_cam / cam0_calib)");
    for (int k = 0; k < n; ++k) {
      const std::string ks = std::to_string(k);
      const fs::path calib = path.parent_path() / m.get<std::string>("cam" + ks + "_calib");
      if (!fs::exists(calib)) throw Error(m.where("cam" + ks + "_calib"), "camera file '" + calib.string() + "' not found");
      yaml::Map cm(yaml::loadFile(calib), calib.string(), "");
      CameraConfig c;
      c.name = cm.get<std::string>("camera_name", "cam" + ks);
      c.name = c.name.empty() ? "cam" + ks : c.name;
      c.folder = "cam" + ks;
      readCamodocal(cm, c);
      c.T_body_cam = m.transform("body_T_cam" + ks);
      c.topic = m.get<std::string>("image" + ks + "_topic", "");
      c.time_offset_s = m.get<double>("td", 0.0);
      cfg.cameras.push_back(std::move(c));
    }
  }
  cfg.imu.accel_noise_density = m.get<double>("acc_n");
  cfg.imu.gyro_noise_density = m.get<double>("gyr_n");
  cfg.imu.accel_random_walk = m.get<double>("acc_w");
  cfg.imu.gyro_random_walk = m.get<double>("gyr_w");
  cfg.imu.gravity_magnitude = m.get<double>("g_norm", 9.81);
  cfg.imu.topic = m.get<std::string>("imu_topic", "");
  cfg.frontend.max_features = m.get<int>("max_cnt", cfg.frontend.max_features);
  cfg.frontend.min_distance_px = m.get<int>("min_dist", cfg.frontend.min_distance_px);
  cfg.frontend.ransac_threshold_px = m.get<double>("F_threshold", cfg.frontend.ransac_threshold_px);
  finalize(cfg, path.string());
  return cfg;
}

Config importCalibration(const fs::path& path, std::optional<CalibrationFormat> format, const std::optional<fs::path>& imu) {
  const CalibrationFormat f = format ? *format : detectCalibrationFormat(path);
  switch (f) {
    case CalibrationFormat::Mcvio: return loadConfig(path);
    case CalibrationFormat::EurocDataset:
      return importEurocDataset(fs::is_directory(path) ? path : path.parent_path().parent_path());
    case CalibrationFormat::Kalibr: return importKalibr(path, imu);
    case CalibrationFormat::Basalt: return importBasalt(path);
    case CalibrationFormat::Vins: return importVins(path);
  }
  throw Error(path.string(), "unknown calibration format");
}

Config configForDataset(const fs::path& dataset, const std::optional<fs::path>& config,
                        const std::vector<std::string>& set) {
  if (!config && isRosBagPath(dataset))
    throw Error(dataset.string(),
                "a ROS bag holds no calibration: pass --config FILE (an mcvio YAML, or a Kalibr, "
                "Basalt or VINS calibration; `mcvio config import` converts one)");
  const Config base = config                               ? importCalibration(*config)
                      : fs::exists(dataset / "mcvio.yaml") ? loadConfig(dataset / "mcvio.yaml")
                                                           : importEurocDataset(dataset);
  return withSettings(base, set);
}

}  // namespace mcvio
