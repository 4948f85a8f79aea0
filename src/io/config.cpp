#include "mcvio/io/config.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <type_traits>

#include "mcvio/core/error.hpp"
#include "mcvio/frontend/lk.hpp"
#include "mcvio/io/config_parse.hpp"
#include "mcvio/io/yaml_node.hpp"

namespace mcvio {

CameraModelPtr CameraConfig::makeModel() const {
  try {
    auto m = makeCameraModel(model, intrinsics, distortion, width, height);
    if (fov_deg != 0.0) return limitFieldOfView(std::move(m), fov_deg);
    return m;
  } catch (const Error& e) {
    throw Error("camera '" + name + "'", e.what());
  }
}

void Config::validate() const {
  const std::string src = source.empty() ? "config" : source;
  if (cameras.empty()) throw Error(atKey(src, "cameras"), "at least one camera is required");
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    const auto& c = cameras[i];
    const std::string key = "cameras[" + std::to_string(i) + "]";
    c.makeModel();
    if (c.rate_hz < 0) throw Error(atKey(src, key + ".rate_hz"), "rate must not be negative");
    for (std::size_t j = 0; j < i; ++j)
      if (cameras[j].name == c.name) throw Error(atKey(src, key + ".name"), "duplicate camera name '" + c.name + "'");
  }
  auto positive = [&](double v, const char* k) {
    if (!(v > 0)) throw Error(atKey(src, std::string("imu.") + k), "must be positive, got " + std::to_string(v));
  };
  positive(imu.rate_hz, "rate_hz");
  positive(imu.gyro_noise_density, "gyroscope_noise_density");
  positive(imu.gyro_random_walk, "gyroscope_random_walk");
  positive(imu.accel_noise_density, "accelerometer_noise_density");
  positive(imu.accel_random_walk, "accelerometer_random_walk");
  positive(imu.gravity_magnitude, "gravity_magnitude");
  positive(imu.accel_range, "accelerometer_range");
  positive(imu.gyro_range, "gyroscope_range");
  const auto& f = frontend;
  auto check = [&](bool ok, const char* k, const std::string& msg) {
    if (!ok) throw Error(atKey(src, k), msg);
  };
  check(f.backend == "cpu" || f.backend == "opencv" || f.backend == "cuda" || f.backend == "auto" ||
            f.backend == "groundtruth",
        "frontend.backend", "must be cpu, opencv, cuda, auto or groundtruth, got '" + f.backend + "'");
  check(f.profile == "accurate" || f.profile == "fast", "frontend.profile", "must be accurate or fast, got '" + f.profile + "'");
  check(f.max_features > 0, "frontend.max_features", "must be positive");
  check(f.min_distance_px >= 0, "frontend.min_distance_px", "must not be negative");
  check(f.detection_margin_px >= 0, "frontend.detection_margin_px", "must not be negative");
  check(f.pyramid_levels >= 0 && f.pyramid_levels <= 8, "frontend.pyramid_levels", "must be in 0..8");
  check(f.fb_level >= 0 && f.fb_level <= f.pyramid_levels, "frontend.fb_level", "must be in 0..pyramid_levels");
  // Both engines hold a window's samples in fixed-size buffers (the CUDA engine's shared memory).
  const int max_window = fe::kMaxLkWindow;
  check(f.lk_window >= 3 && f.lk_window <= max_window && f.lk_window % 2 == 1, "frontend.lk_window",
        "must be odd, 3 to " + std::to_string(max_window));
  check(f.lk_max_iterations > 0, "frontend.lk_max_iterations", "must be positive");
  check(f.lk_epsilon_px > 0, "frontend.lk_epsilon_px", "must be positive");
  check(f.ransac_threshold_px > 0, "frontend.ransac_threshold_px", "must be positive");
  check(f.harris_block_size >= 3 && f.harris_block_size % 2 == 1, "frontend.harris_block_size", "must be odd and at least 3");
  check(f.harris_quality > 0 && f.harris_quality < 1, "frontend.harris_quality", "must lie in (0, 1)");
  check(f.nms_radius_px >= 1, "frontend.nms_radius_px", "must be at least 1");
  check(f.detection_level >= 0 && f.detection_level <= f.pyramid_levels, "frontend.detection_level",
        "must be between 0 and frontend.pyramid_levels");
  check(f.groundtruth_noise_px >= 0, "frontend.groundtruth_noise_px", "must not be negative");
  check(f.groundtruth_noise_correlation >= 0 && f.groundtruth_noise_correlation < 1, "frontend.groundtruth_noise_correlation",
        "must lie in [0, 1)");
  check(f.lk_affine_iterations >= 0, "frontend.lk_affine_iterations", "must not be negative");
  check(f.anchor_window >= 5 && f.anchor_window <= max_window && f.anchor_window % 2 == 1, "frontend.anchor_window",
        "must be odd, 5 to " + std::to_string(max_window));
  check(f.anchor_max_shift_px > 0, "frontend.anchor_max_shift_px", "must be positive");
  check(f.anchor_huber_scale >= 0, "frontend.anchor_huber_scale", "must not be negative (0 turns the robust weights off)");
  check(f.anchor_min_ncc >= -1 && f.anchor_min_ncc < 1, "frontend.anchor_min_ncc", "must lie in [-1, 1) (-1 accepts every refinement)");
  const auto& e = estimator;
  check(e.window_size >= 4, "estimator.window_size", "must be at least 4");
  check(e.keyframe_parallax_px > 0, "estimator.keyframe_parallax_px", "must be positive");
  check(e.max_keyframe_interval_s >= 0 && e.max_keyframe_interval_s <= 1e6, "estimator.max_keyframe_interval_s",
        "must lie in [0, 1e6] s (0: no limit)");
  check(e.cauchy_scale_px > 0, "estimator.cauchy_scale_px", "must be positive");
  check(e.pixel_noise_px > 0, "estimator.pixel_noise_px", "must be positive");
  check(e.max_iterations > 0, "estimator.max_iterations", "must be positive");
  check(e.settle_error_px >= 0, "estimator.settle_error_px", "must not be negative (0: every solve converges)");
  check(e.max_solver_time_s > 0, "estimator.max_solver_time_s", "must be positive");
  check(e.num_threads > 0, "estimator.num_threads", "must be positive");
  check(e.function_tolerance > 0 && e.function_tolerance < 1, "estimator.function_tolerance", "must be in (0, 1)");
  check(e.max_landmarks_per_camera >= 0, "estimator.max_landmarks_per_camera", "must be 0 (all) or positive");
  check(e.min_depth_m > 0 && e.max_depth_m > e.min_depth_m, "estimator.max_depth_m",
        "needs 0 < estimator.min_depth_m < estimator.max_depth_m");
  check(e.min_triangulation_parallax_px >= 0, "estimator.min_triangulation_parallax_px", "must not be negative");
  check(e.outlier_threshold_px > 0, "estimator.outlier_threshold_px", "must be positive");
  check(e.max_accel_bias > 0, "estimator.max_accel_bias", "must be positive");
  check(e.max_gyro_bias > 0, "estimator.max_gyro_bias", "must be positive");
  check(e.max_position_jump_m > 0, "estimator.max_position_jump_m", "must be positive");
  check(e.max_rotation_jump_deg > 0, "estimator.max_rotation_jump_deg", "must be positive");
  check(e.min_tracked_landmarks >= 0, "estimator.min_tracked_landmarks", "must not be negative");
  check(e.max_blind_time_s > 0, "estimator.max_blind_time_s", "must be positive");
  check(e.max_imu_gap_s > 0, "estimator.max_imu_gap_s", "must be positive");
  check(e.max_imu_bridge_s >= 0 && std::isfinite(e.max_imu_bridge_s), "estimator.max_imu_bridge_s",
        "must be a time in seconds (at most estimator.max_imu_gap_s: every gap resets)");
  check(e.max_outlier_share > 0 && e.max_outlier_share <= 1, "estimator.max_outlier_share", "must be in (0, 1]");
  check(initializer.min_tracked_features > 0, "initializer.min_tracked_features", "must be positive");
  check(initializer.min_parallax_px > 0, "initializer.min_parallax_px", "must be positive");
  check(initializer.max_scale_uncertainty > 0, "initializer.max_scale_uncertainty", "must be positive");
  check(initializer.accel_bias_sigma >= 0 && std::isfinite(initializer.accel_bias_sigma),
        "initializer.accel_bias_sigma", "must be 0 (the bias taken as 0) or the prior's standard deviation in m/s^2");
  check(initializer.ground_height_m >= 0 && std::isfinite(initializer.ground_height_m), "initializer.ground_height_m",
        "must be 0 (unknown) or the body's height above the floor in metres");
  check(initializer.min_window_span_s >= 0 && std::isfinite(initializer.min_window_span_s),
        "initializer.min_window_span_s", "must be a time in seconds, not negative");
  check(initializer.min_window_span_vibrating_s >= 0 && std::isfinite(initializer.min_window_span_vibrating_s),
        "initializer.min_window_span_vibrating_s", "must be a time in seconds, not negative");
  check(initializer.min_window_frames >= 4, "initializer.min_window_frames", "must be at least 4");
  check(initializer.static_max_gyro_bias > 0, "initializer.static_max_gyro_bias", "must be positive");
  check(initializer.static_window_s > 0, "initializer.static_window_s", "must be positive");
  check(initializer.static_max_pixel_motion > 0, "initializer.static_max_pixel_motion", "must be positive");
  auto loopPositive = [&](double x, const char* key) { check(x > 0 && std::isfinite(x), key, "must be positive"); };
  check(loop.min_gap_s >= 0 && std::isfinite(loop.min_gap_s), "loop.min_gap_s",
        "must be a time in seconds, not negative");
  loopPositive(loop.search_radius_m, "loop.search_radius_m");
  check(loop.search_radius_per_m >= 0 && std::isfinite(loop.search_radius_per_m), "loop.search_radius_per_m",
        "must not be negative");
  check(loop.candidates > 0, "loop.candidates", "must be positive");
  check(loop.max_descriptor_distance > 0 && loop.max_descriptor_distance <= 256, "loop.max_descriptor_distance",
        "must be a number of bits in 1..256");
  check(loop.match_ratio > 0 && loop.match_ratio <= 1, "loop.match_ratio", "must be in (0, 1]");
  check(loop.min_inliers >= 3, "loop.min_inliers", "must be at least 3");
  loopPositive(loop.inlier_angle_deg, "loop.inlier_angle_deg");
  check(loop.optimize_every > 0, "loop.optimize_every", "must be positive");
  loopPositive(loop.odometry_sigma_per_m, "loop.odometry_sigma_per_m");
  loopPositive(loop.odometry_sigma_yaw_deg_per_m, "loop.odometry_sigma_yaw_deg_per_m");
  loopPositive(loop.loop_sigma_m, "loop.loop_sigma_m");
  loopPositive(loop.loop_sigma_yaw_deg, "loop.loop_sigma_yaw_deg");
}

CameraConfig parseCameraConfig(yaml::Map m, std::size_t index) {
  CameraConfig c;
  c.name = m.get<std::string>("name", "cam" + std::to_string(index));
  const auto model = m.get<std::string>("model");
  const auto type = parseCameraModelType(model);
  if (!type)
    throw Error(m.where("model"), "unknown camera model '" + model +
                                      "' (known: pinhole-radtan, kannala-brandt, mei, double-sphere, eucm)");
  c.model = *type;
  c.intrinsics = m.get<std::vector<double>>("intrinsics");
  c.distortion = m.get<std::vector<double>>("distortion", {});
  const auto res = m.get<std::vector<int>>("resolution");
  if (res.size() != 2) throw Error(m.where("resolution"), "expected [width, height]");
  c.width = res[0];
  c.height = res[1];
  c.rate_hz = m.get<double>("rate_hz", 0.0);
  c.T_body_cam = m.transform("T_body_cam");
  c.time_offset_s = m.get<double>("time_offset_s", 0.0);
  c.fov_deg = m.get<double>("fov_deg", 0.0);
  if (c.fov_deg != 0.0 && !(c.fov_deg > 0.0 && c.fov_deg <= 360.0))
    throw Error(m.where("fov_deg"), "must lie in (0, 360] degrees (or be left out), got " + std::to_string(c.fov_deg));
  c.mask = m.get<std::string>("mask", "");
  c.topic = m.get<std::string>("topic", "");
  c.folder = m.get<std::string>("folder", c.name);
  m.finish();
  try {
    c.makeModel();
  } catch (const Error& e) {
    throw Error(m.where("intrinsics"), e.what());
  }
  return c;
}

void parseImuConfig(yaml::Map& imu, ImuConfig& out) {
  out.rate_hz = imu.get<double>("rate_hz");
  out.gyro_noise_density = imu.get<double>("gyroscope_noise_density");
  out.gyro_random_walk = imu.get<double>("gyroscope_random_walk");
  out.accel_noise_density = imu.get<double>("accelerometer_noise_density");
  out.accel_random_walk = imu.get<double>("accelerometer_random_walk");
  out.gravity_magnitude = imu.get("gravity_magnitude", out.gravity_magnitude);
  out.accel_range = imu.get("accelerometer_range", out.accel_range);
  out.gyro_range = imu.get("gyroscope_range", out.gyro_range);
  out.topic = imu.get<std::string>("topic", "");
}

std::string ImuConfig::implausible(const Vec3& gyro, const Vec3& accel) const {
  static constexpr const char* kAxis[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(gyro[k])) return fmt::format("w_{} is not finite", kAxis[k]);
    if (!std::isfinite(accel[k])) return fmt::format("a_{} is not finite", kAxis[k]);
  }
  for (int k = 0; k < 3; ++k) {
    if (std::abs(gyro[k]) > gyro_range)
      return fmt::format("w_{} = {:g} rad/s beyond imu.gyroscope_range {:g}", kAxis[k], gyro[k], gyro_range);
    if (std::abs(accel[k]) > accel_range)
      return fmt::format("a_{} = {:g} m/s^2 beyond imu.accelerometer_range {:g}", kAxis[k], accel[k], accel_range);
  }
  return {};
}

namespace {

// Each options block lists its keys once; parsing and writing both walk this list.
template <class O, class V>
void frontendFields(O& f, V&& v) {
  v("backend", f.backend);
  v("profile", f.profile);
  v("max_features", f.max_features);
  v("min_distance_px", f.min_distance_px);
  v("pyramid_levels", f.pyramid_levels);
  v("lk_window", f.lk_window);
  v("lk_affine_iterations", f.lk_affine_iterations);
  v("lk_max_iterations", f.lk_max_iterations);
  v("anchor_refinement", f.anchor_refinement);
  v("anchor_window", f.anchor_window);
  v("anchor_max_shift_px", f.anchor_max_shift_px);
  v("anchor_huber_scale", f.anchor_huber_scale);
  v("anchor_min_ncc", f.anchor_min_ncc);
  v("lk_epsilon_px", f.lk_epsilon_px);
  v("fb_threshold_px", f.fb_threshold_px);
  v("fb_level", f.fb_level);
  v("ransac_threshold_px", f.ransac_threshold_px);
  v("harris_block_size", f.harris_block_size);
  v("harris_k", f.harris_k);
  v("harris_quality", f.harris_quality);
  v("nms_radius_px", f.nms_radius_px);
  v("detection_level", f.detection_level);
  v("gyro_prediction", f.gyro_prediction);
  v("use_model_mask", f.use_model_mask);
  v("detection_margin_px", f.detection_margin_px);
  v("groundtruth_noise_px", f.groundtruth_noise_px);
  v("groundtruth_noise_correlation", f.groundtruth_noise_correlation);
}

template <class O, class V>
void estimatorFields(O& e, V&& v) {
  v("window_size", e.window_size);
  v("keyframe_parallax_px", e.keyframe_parallax_px);
  v("max_keyframe_interval_s", e.max_keyframe_interval_s);
  v("keyframe_min_tracked", e.keyframe_min_tracked);
  v("imu_noise_from_data", e.imu_noise_from_data);
  v("cauchy_scale_px", e.cauchy_scale_px);
  v("pixel_noise_px", e.pixel_noise_px);
  v("camera_weights", e.camera_weights);
  v("estimate_extrinsics", e.estimate_extrinsics);
  v("estimate_time_offset", e.estimate_time_offset);
  v("max_iterations", e.max_iterations);
  v("function_tolerance", e.function_tolerance);
  v("settle_error_px", e.settle_error_px);
  v("max_solver_time_s", e.max_solver_time_s);
  v("num_threads", e.num_threads);
  v("max_landmarks_per_camera", e.max_landmarks_per_camera);
  v("min_depth_m", e.min_depth_m);
  v("max_depth_m", e.max_depth_m);
  v("min_triangulation_parallax_px", e.min_triangulation_parallax_px);
  v("outlier_threshold_px", e.outlier_threshold_px);
  v("max_accel_bias", e.max_accel_bias);
  v("max_gyro_bias", e.max_gyro_bias);
  v("max_position_jump_m", e.max_position_jump_m);
  v("max_rotation_jump_deg", e.max_rotation_jump_deg);
  v("min_tracked_landmarks", e.min_tracked_landmarks);
  v("max_blind_time_s", e.max_blind_time_s);
  v("max_imu_gap_s", e.max_imu_gap_s);
  v("max_imu_bridge_s", e.max_imu_bridge_s);
  v("max_outlier_share", e.max_outlier_share);
}

template <class O, class V>
void initializerFields(O& i, V&& v) {
  v("min_tracked_features", i.min_tracked_features);
  v("min_parallax_px", i.min_parallax_px);
  v("max_gravity_error", i.max_gravity_error);
  v("max_scale_uncertainty", i.max_scale_uncertainty);
  v("accel_bias_sigma", i.accel_bias_sigma);
  v("rig_scale", i.rig_scale);
  v("ground_height_m", i.ground_height_m);
  v("allow_static_start", i.allow_static_start);
  v("static_max_gyro_std", i.static_max_gyro_std);
  v("static_max_accel_std", i.static_max_accel_std);
  v("min_window_frames", i.min_window_frames);
  v("min_window_span_s", i.min_window_span_s);
  v("min_window_span_vibrating_s", i.min_window_span_vibrating_s);
  v("static_max_gyro_bias", i.static_max_gyro_bias);
  v("static_window_s", i.static_window_s);
  v("static_max_pixel_motion", i.static_max_pixel_motion);
}

template <class O, class Fields>
void parseBlock(yaml::Map& root, const char* key, O& options, Fields fields) {
  if (!root.has(key)) {
    root.ignore(key);
    return;
  }
  yaml::Map m = root.map(key);
  fields(options, [&](const char* k, auto& field) { field = m.get(k, field); });
  m.finish();
}

// Writes the block's keys; with `all` false only those that differ from the defaults, so a
// written config does not freeze today's defaults into a dataset.
template <class O, class Fields>
void emitBlock(YAML::Emitter& out, const char* key, const O& options, Fields fields, bool all,
               const O& defaults = O{}) {
  std::vector<const char*> changed;
  fields(options, [&](const char* k, const auto& field) {
    bool differs = true;
    fields(defaults, [&](const char* dk, const auto& d) {
      if constexpr (std::is_same_v<std::decay_t<decltype(d)>, std::decay_t<decltype(field)>>)
        if (std::string_view(dk) == k) differs = !(d == field);
    });
    if (all || differs) changed.push_back(k);
  });
  if (changed.empty()) return;
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  fields(options, [&](const char* k, const auto& field) {
    if (std::find_if(changed.begin(), changed.end(), [&](const char* c) { return std::string_view(c) == k; }) != changed.end())
      out << YAML::Key << k << YAML::Value << field;
  });
  out << YAML::EndMap;
}

constexpr auto kFrontendFields = [](auto& o, auto&& v) { frontendFields(o, v); };
constexpr auto kEstimatorFields = [](auto& o, auto&& v) { estimatorFields(o, v); };
constexpr auto kInitializerFields = [](auto& o, auto&& v) { initializerFields(o, v); };

template <class O, class V>
void loopFields(O& l, V&& v) {
  v("enable", l.enable);
  v("min_gap_s", l.min_gap_s);
  v("search_radius_m", l.search_radius_m);
  v("search_radius_per_m", l.search_radius_per_m);
  v("candidates", l.candidates);
  v("max_descriptor_distance", l.max_descriptor_distance);
  v("match_ratio", l.match_ratio);
  v("min_inliers", l.min_inliers);
  v("inlier_angle_deg", l.inlier_angle_deg);
  v("optimize_every", l.optimize_every);
  v("odometry_sigma_per_m", l.odometry_sigma_per_m);
  v("odometry_sigma_yaw_deg_per_m", l.odometry_sigma_yaw_deg_per_m);
  v("loop_sigma_m", l.loop_sigma_m);
  v("loop_sigma_yaw_deg", l.loop_sigma_yaw_deg);
}
constexpr auto kLoopFields = [](auto& o, auto&& v) { loopFields(o, v); };

}  // namespace

namespace {

Config parseConfigNode(const YAML::Node& root_node, const std::string& source, bool validate) {
  yaml::Map root(root_node, source, "");
  Config cfg;
  cfg.source = source;
  const YAML::Node cams = root.node("cameras");
  if (!cams.IsSequence() || cams.size() == 0) throw Error(root.where("cameras"), "expected a non-empty list of cameras");
  for (std::size_t i = 0; i < cams.size(); ++i)
    cfg.cameras.push_back(parseCameraConfig(yaml::Map(cams[i], source, "cameras[" + std::to_string(i) + "]"), i));

  yaml::Map imu = root.map("imu");
  parseImuConfig(imu, cfg.imu);
  imu.finish();

  // The profile first: it sets the defaults the block's other keys then override.
  if (root.has("frontend")) {
    yaml::Map f = root.map("frontend");
    const auto profile = f.get<std::string>("profile", cfg.frontend.profile);
    if (!applyFrontendProfile(cfg.frontend, profile))
      throw Error(f.where("profile"), "must be accurate or fast, got '" + profile + "'");
  }
  parseBlock(root, "frontend", cfg.frontend, kFrontendFields);
  parseBlock(root, "estimator", cfg.estimator, kEstimatorFields);
  parseBlock(root, "initializer", cfg.initializer, kInitializerFields);
  parseBlock(root, "loop", cfg.loop, kLoopFields);
  root.ignore("mcvio_config_version");
  root.finish();
  if (validate) cfg.validate();
  return cfg;
}

// One `--set` path's step: a key, with an index where it names a list's element ("cameras[1]").
struct KeyStep {
  std::string key;
  std::optional<std::size_t> index;
};

std::vector<KeyStep> keySteps(const std::string& path, const std::string& src) {
  std::vector<KeyStep> steps;
  std::size_t from = 0;
  while (true) {
    const std::size_t dot = path.find('.', from);
    std::string part = path.substr(from, dot == std::string::npos ? std::string::npos : dot - from);
    KeyStep step;
    if (const auto open = part.find('['); open != std::string::npos) {
      const std::string digits = part.substr(open + 1, part.size() - open - 2);
      if (part.back() != ']' || digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos ||
          digits.size() > 6)
        throw Error(src, "'" + part + "': an index is written key[N], N a number");
      step.index = static_cast<std::size_t>(std::stoul(digits));
      part.resize(open);
    }
    if (part.empty())
      throw Error(src, "the key '" + path + "' has an empty step; keys are written like estimator.window_size");
    step.key = part;
    steps.push_back(step);
    if (dot == std::string::npos) return steps;
    from = dot + 1;
  }
}

// Puts `value` at `steps` under `node`, making the maps on the way that are not there yet
// (an options block the config leaves at its defaults); a list must already hold the element.
void setAt(YAML::Node node, const std::vector<KeyStep>& steps, std::size_t i, const YAML::Node& value,
           const std::string& src) {
  const KeyStep& s = steps[i];
  const bool last = i + 1 == steps.size();
  if (!node.IsMap()) throw Error(src, "'" + s.key + "' is inside a value that is not a map of keys");
  if (s.index) {
    YAML::Node list = node[s.key];
    if (!list.IsSequence()) throw Error(src, "'" + s.key + "' is not a list here");
    if (*s.index >= list.size())
      throw Error(src, fmt::format("{}[{}]: the list has {} element(s)", s.key, *s.index, list.size()));
    if (last)
      list[*s.index] = value;
    else
      setAt(list[*s.index], steps, i + 1, value, src);
    return;
  }
  if (last) {
    node.remove(s.key);  // a new key carries no line of the text it was read from
    node[s.key] = value;
    return;
  }
  if (!node[s.key]) node[s.key] = YAML::Node(YAML::NodeType::Map);
  setAt(node[s.key], steps, i + 1, value, src);
}

}  // namespace

Config parseConfig(const std::string& text, const std::string& source) {
  return parseConfigNode(yaml::loadString(text, source), source, true);
}

Config withSettings(const Config& config, const std::vector<std::string>& settings) {
  if (settings.empty()) return config;
  const std::string base = config.source.empty() ? "config" : config.source;
  YAML::Node root = yaml::loadString(configToYaml(config), base);
  for (const auto& s : settings) {
    const std::string src = "--set " + s;
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0) throw Error(src, "expected KEY=VALUE, e.g. estimator.window_size=12");
    YAML::Node value;
    try {
      value = YAML::Load(s.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw Error(src, "the value is not YAML: " + e.msg);
    }
    setAt(root, keySteps(s.substr(0, eq), src), 0, value, src);
    // Read as a file with it would be, so that an unknown key or a wrong type names this
    // setting; the values' cross-checks wait for all of them (a depth range set in two).
    parseConfigNode(root, src, false);
  }
  Config out = parseConfigNode(root, base + " with --set " + fmt::format("{}", fmt::join(settings, " --set ")), true);
  out.source = config.source;  // masks stay relative to the config file
  return out;
}

Config loadConfig(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string(), "cannot open config file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseConfig(ss.str(), path.string());
}

namespace {

void emitList(YAML::Emitter& out, const std::vector<double>& v) {
  out << YAML::Flow << YAML::BeginSeq;
  for (double x : v) out << x;
  out << YAML::EndSeq;
}

}  // namespace

std::string configToYaml(const Config& cfg, bool all_options) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "mcvio_config_version" << YAML::Value << 1;
  out << YAML::Key << "cameras" << YAML::Value << YAML::BeginSeq;
  for (const auto& c : cfg.cameras) {
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << c.name;
    out << YAML::Key << "model" << YAML::Value << std::string(cameraModelName(c.model));
    out << YAML::Key << "intrinsics" << YAML::Value;
    emitList(out, c.intrinsics);
    out << YAML::Key << "distortion" << YAML::Value;
    emitList(out, c.distortion);
    out << YAML::Key << "resolution" << YAML::Value << YAML::Flow << YAML::BeginSeq << c.width << c.height << YAML::EndSeq;
    out << YAML::Key << "rate_hz" << YAML::Value << c.rate_hz;
    out << YAML::Key << "T_body_cam" << YAML::Value << YAML::BeginSeq;
    const Mat4 T = c.T_body_cam.matrix();
    for (int r = 0; r < 4; ++r) {
      out << YAML::Flow << YAML::BeginSeq;
      for (int k = 0; k < 4; ++k) out << T(r, k);
      out << YAML::EndSeq;
    }
    out << YAML::EndSeq;
    out << YAML::Key << "time_offset_s" << YAML::Value << c.time_offset_s;
    if (c.fov_deg != 0.0) out << YAML::Key << "fov_deg" << YAML::Value << c.fov_deg;
    if (!c.mask.empty()) out << YAML::Key << "mask" << YAML::Value << c.mask;
    if (!c.topic.empty()) out << YAML::Key << "topic" << YAML::Value << c.topic;
    out << YAML::Key << "folder" << YAML::Value << c.folder;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  const auto& i = cfg.imu;
  out << YAML::Key << "imu" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "rate_hz" << YAML::Value << i.rate_hz;
  out << YAML::Key << "gyroscope_noise_density" << YAML::Value << i.gyro_noise_density;
  out << YAML::Key << "gyroscope_random_walk" << YAML::Value << i.gyro_random_walk;
  out << YAML::Key << "accelerometer_noise_density" << YAML::Value << i.accel_noise_density;
  out << YAML::Key << "accelerometer_random_walk" << YAML::Value << i.accel_random_walk;
  out << YAML::Key << "gravity_magnitude" << YAML::Value << i.gravity_magnitude;
  const ImuConfig defaults;
  if (i.accel_range != defaults.accel_range) out << YAML::Key << "accelerometer_range" << YAML::Value << i.accel_range;
  if (i.gyro_range != defaults.gyro_range) out << YAML::Key << "gyroscope_range" << YAML::Value << i.gyro_range;
  if (!i.topic.empty()) out << YAML::Key << "topic" << YAML::Value << i.topic;
  out << YAML::EndMap;
  // Against the profile's values: a fast config says `profile: fast`, not the keys it implies
  // (and a --set of the profile changes them all).
  FrontendOptions profile_defaults;
  applyFrontendProfile(profile_defaults, cfg.frontend.profile);
  profile_defaults.profile = FrontendOptions{}.profile;
  emitBlock(out, "frontend", cfg.frontend, kFrontendFields, all_options, profile_defaults);
  emitBlock(out, "estimator", cfg.estimator, kEstimatorFields, all_options);
  emitBlock(out, "initializer", cfg.initializer, kInitializerFields, all_options);
  emitBlock(out, "loop", cfg.loop, kLoopFields, all_options);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void saveConfig(const Config& config, const std::filesystem::path& path, bool all_options) {
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path);
  if (!out) throw Error(path.string(), "cannot write config file");
  out << "# mcvio configuration; keys are documented in docs/config.md\n" << configToYaml(config, all_options);
  if (!out) throw Error(path.string(), "write failed");
}

}  // namespace mcvio
