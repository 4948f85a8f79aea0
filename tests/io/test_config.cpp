#include <gtest/gtest.h>

#include <cmath>

#include "mcvio/core/error.hpp"
#include "mcvio/io/config.hpp"
#include "test_support.hpp"

using namespace mcvio;

namespace {

const char* kValid = R"(cameras:
  - name: front
    model: pinhole-radtan
    intrinsics: [458.654, 457.296, 367.215, 248.375]
    distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
    resolution: [752, 480]
    rate_hz: 20
    T_body_cam: [[0, 0, 1, 0.1], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]]
  - name: back
    model: double-sphere
    intrinsics: [349.7, 348.7, 365.9, 249.3, -0.24, 0.567]
    resolution: [752, 480]
    T_body_cam: [0, 0, -1, -0.1, 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 0, 1]
    time_offset_s: 0.004
imu:
  rate_hz: 200
  gyroscope_noise_density: 1.6968e-04
  gyroscope_random_walk: 1.9393e-05
  accelerometer_noise_density: 2.0e-3
  accelerometer_random_walk: 3.0e-3
frontend:
  max_features: 120
estimator:
  window_size: 8
)";

std::string errorOf(const std::string& text) {
  try {
    parseConfig(text, "test.yaml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  return s.replace(pos, from.size(), to);
}

}  // namespace

TEST(Config, ParsesAllBlocks) {
  const Config c = parseConfig(kValid, "test.yaml");
  ASSERT_EQ(c.cameras.size(), 2u);
  EXPECT_EQ(c.cameras[0].name, "front");
  EXPECT_EQ(c.cameras[0].folder, "front");
  EXPECT_EQ(c.cameras[1].model, CameraModelType::DoubleSphere);
  EXPECT_DOUBLE_EQ(c.cameras[1].time_offset_s, 0.004);
  EXPECT_LT((c.cameras[0].T_body_cam.p() - Vec3(0.1, 0, 0)).norm(), 1e-15);
  // The optical axis (z of the camera) points along body x.
  EXPECT_LT((c.cameras[0].T_body_cam.R() * Vec3::UnitZ() - Vec3::UnitX()).norm(), 1e-12);
  EXPECT_EQ(c.frontend.max_features, 120);
  EXPECT_EQ(c.frontend.lk_window, FrontendOptions{}.lk_window);  // default kept
  EXPECT_EQ(c.estimator.window_size, 8);
  EXPECT_DOUBLE_EQ(c.imu.gravity_magnitude, 9.81);
}

TEST(Config, WriteReadRoundTrip) {
  const Config a = parseConfig(kValid, "test.yaml");
  const Config b = parseConfig(configToYaml(a), "roundtrip.yaml");
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (std::size_t i = 0; i < a.cameras.size(); ++i) {
    EXPECT_EQ(a.cameras[i].intrinsics, b.cameras[i].intrinsics);
    EXPECT_EQ(a.cameras[i].distortion, b.cameras[i].distortion);
    EXPECT_LT((a.cameras[i].T_body_cam.matrix() - b.cameras[i].T_body_cam.matrix()).norm(), 1e-15);
    EXPECT_EQ(a.cameras[i].time_offset_s, b.cameras[i].time_offset_s);
  }
  EXPECT_EQ(a.imu.gyro_noise_density, b.imu.gyro_noise_density);
  EXPECT_EQ(b.frontend.max_features, 120);
  // A lens's field of view is written only where set, and read back.
  const Config c = parseConfig(replace(kValid, "    rate_hz: 20", "    rate_hz: 20\n    fov_deg: 190"), "fov.yaml");
  EXPECT_DOUBLE_EQ(c.cameras[0].fov_deg, 190.0);
  EXPECT_DOUBLE_EQ(c.cameras[0].makeModel()->fieldOfViewDeg(), 190.0);
  EXPECT_EQ(configToYaml(a).find("fov_deg"), std::string::npos);
  EXPECT_DOUBLE_EQ(parseConfig(configToYaml(c), "roundtrip.yaml").cameras[0].fov_deg, 190.0);
  EXPECT_EQ(b.estimator.window_size, 8);
}

TEST(Config, FrontendProfileSetsDefaultsThatKeysOverride) {
  const Config accurate = parseConfig(kValid, "test.yaml");
  EXPECT_EQ(accurate.frontend.profile, "accurate");
  EXPECT_TRUE(accurate.frontend.anchor_refinement);
  EXPECT_EQ(accurate.frontend.fb_level, 0);
  const Config fast = parseConfig(replace(kValid, "  max_features: 120", "  max_features: 120\n  profile: fast"), "fast.yaml");
  EXPECT_EQ(fast.frontend.profile, "fast");
  EXPECT_FALSE(fast.frontend.anchor_refinement);
  EXPECT_EQ(fast.frontend.fb_level, 1);
  EXPECT_EQ(fast.frontend.max_features, 120);  // the block's other keys still apply
  // A key given beside the profile wins, wherever it stands in the block.
  const Config mixed = parseConfig(replace(kValid, "  max_features: 120", "  fb_level: 0\n  max_features: 120\n  profile: fast"), "mixed.yaml");
  EXPECT_FALSE(mixed.frontend.anchor_refinement);
  EXPECT_EQ(mixed.frontend.fb_level, 0);
  // Written and read back, the profile and its keys survive.
  const Config back = parseConfig(configToYaml(fast), "roundtrip.yaml");
  EXPECT_EQ(back.frontend.profile, "fast");
  EXPECT_FALSE(back.frontend.anchor_refinement);
  EXPECT_EQ(back.frontend.fb_level, 1);
  const std::string msg = errorOf(replace(kValid, "  max_features: 120", "  max_features: 120\n  profile: fastest"));
  EXPECT_NE(msg.find("frontend.profile"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'fastest'"), std::string::npos) << msg;
  FrontendOptions o;
  EXPECT_FALSE(applyFrontendProfile(o, "turbo"));
  EXPECT_EQ(o.profile, "accurate");
  EXPECT_TRUE(o.anchor_refinement);
}

TEST(Config, UnknownKeyNamesFileKeyAndLine) {
  const std::string msg = errorOf(replace(kValid, "    rate_hz: 20", "    rate_hz: 20\n    expsure: 3"));
  EXPECT_NE(msg.find("test.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("cameras[0].expsure"), std::string::npos) << msg;
  EXPECT_NE(msg.find("line 8"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown key"), std::string::npos) << msg;
  const std::string top = errorOf(std::string(kValid) + "frotnend:\n  max_features: 3\n");
  EXPECT_NE(top.find("'frotnend'"), std::string::npos) << top;
  const std::string nested = errorOf(replace(kValid, "  max_features: 120", "  max_feature: 120"));
  EXPECT_NE(nested.find("frontend.max_feature"), std::string::npos) << nested;
}

TEST(Config, MissingKeyIsNamed) {
  const std::string msg = errorOf(replace(kValid, "  gyroscope_noise_density: 1.6968e-04\n", ""));
  EXPECT_NE(msg.find("imu.gyroscope_noise_density"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing"), std::string::npos) << msg;
  const std::string cam = errorOf(replace(kValid, "    resolution: [752, 480]\n    rate_hz: 20\n", "    rate_hz: 20\n"));
  EXPECT_NE(cam.find("cameras[0].resolution"), std::string::npos) << cam;
}

TEST(Config, WrongTypesAndValues) {
  std::string msg = errorOf(replace(kValid, "max_features: 120", "max_features: many"));
  EXPECT_NE(msg.find("frontend.max_features"), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected an integer, got 'many'"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "model: double-sphere", "model: fisheye-624"));
  EXPECT_NE(msg.find("unknown camera model 'fisheye-624'"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "[-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]", "[-0.28, 0.07]"));
  EXPECT_NE(msg.find("cameras[0].intrinsics"), std::string::npos) << msg;
  EXPECT_NE(msg.find("distortion has 2 values"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "[[0, 0, 1, 0.1], [-1, 0, 0, 0]", "[[0, 0, 2, 0.1], [-1, 0, 0, 0]"));
  EXPECT_NE(msg.find("not a rotation"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "accelerometer_random_walk: 3.0e-3", "accelerometer_random_walk: .nan"));
  EXPECT_NE(msg.find("not finite"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "accelerometer_random_walk: 3.0e-3", "accelerometer_random_walk: -3.0e-3"));
  EXPECT_NE(msg.find("imu.accelerometer_random_walk"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "  max_features: 120", "  max_features: 120\n  anchor_min_ncc: 1.2"));
  EXPECT_NE(msg.find("frontend.anchor_min_ncc"), std::string::npos) << msg;
  EXPECT_EQ(parseConfig(replace(kValid, "  max_features: 120", "  max_features: 120\n  anchor_min_ncc: 0.7"), "test.yaml").frontend.anchor_min_ncc, 0.7);
  msg = errorOf(replace(kValid, "    rate_hz: 20", "    rate_hz: 20\n    fov_deg: 400"));
  EXPECT_NE(msg.find("cameras[0].fov_deg"), std::string::npos) << msg;
  EXPECT_NE(msg.find("(0, 360]"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "  max_features: 120", "  max_features: 120\n  detection_margin_px: -1"));
  EXPECT_NE(msg.find("frontend.detection_margin_px"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "  max_features: 120", "  max_features: 120\n  lk_window: 33"));
  EXPECT_NE(msg.find("frontend.lk_window"), std::string::npos) << msg;
  EXPECT_NE(msg.find("3 to 31"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "  max_features: 120", "  max_features: 120\n  anchor_window: 20"));
  EXPECT_NE(msg.find("frontend.anchor_window"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "  max_features: 120", "  max_features: 120\n  fb_level: 4"));
  EXPECT_NE(msg.find("frontend.fb_level"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "window_size: 8", "window_size: 2"));
  EXPECT_NE(msg.find("estimator.window_size"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "window_size: 8", "window_size: 8\n  max_outlier_share: 1.5"));
  EXPECT_NE(msg.find("estimator.max_outlier_share"), std::string::npos) << msg;
  for (const char* bad : {"-0.5", ".nan"}) {
    msg = errorOf(replace(kValid, "window_size: 8", std::string("window_size: 8\n  max_keyframe_interval_s: ") + bad));
    EXPECT_NE(msg.find("estimator.max_keyframe_interval_s"), std::string::npos) << msg;
  }
  msg = errorOf(replace(kValid, "name: back", "name: front"));
  EXPECT_NE(msg.find("duplicate camera name"), std::string::npos) << msg;
  msg = errorOf(replace(kValid, "  window_size: 8", "  window_size: 8\ninitializer:\n  ground_height_m: -0.4"));
  EXPECT_NE(msg.find("initializer.ground_height_m"), std::string::npos) << msg;
  const Config g =
      parseConfig(replace(kValid, "  window_size: 8", "  window_size: 8\ninitializer:\n  ground_height_m: 0.4"), "g.yaml");
  EXPECT_DOUBLE_EQ(g.initializer.ground_height_m, 0.4);
  EXPECT_DOUBLE_EQ(parseConfig(configToYaml(g), "roundtrip.yaml").initializer.ground_height_m, 0.4);
  for (const char* bad : {"-0.1", ".inf"}) {
    msg = errorOf(
        replace(kValid, "  window_size: 8", std::string("  window_size: 8\ninitializer:\n  accel_bias_sigma: ") + bad));
    EXPECT_NE(msg.find("initializer.accel_bias_sigma"), std::string::npos) << msg;
  }
  EXPECT_DOUBLE_EQ(
      parseConfig(replace(kValid, "  window_size: 8", "  window_size: 8\ninitializer:\n  accel_bias_sigma: 0"),
                  "b.yaml")
          .initializer.accel_bias_sigma,
      0.0);
  for (const char* key : {"min_window_span_s", "min_window_span_vibrating_s"}) {
    msg =
        errorOf(replace(kValid, "  window_size: 8", std::string("  window_size: 8\ninitializer:\n  ") + key + ": -1"));
    EXPECT_NE(msg.find(std::string("initializer.") + key), std::string::npos) << msg;
  }
  const Config v = parseConfig(
      replace(kValid, "  window_size: 8", "  window_size: 8\ninitializer:\n  min_window_span_vibrating_s: 3.5"),
      "v.yaml");
  EXPECT_DOUBLE_EQ(v.initializer.min_window_span_vibrating_s, 3.5);
  EXPECT_DOUBLE_EQ(parseConfig(configToYaml(v), "roundtrip.yaml").initializer.min_window_span_vibrating_s, 3.5);
}

TEST(Config, TheImusRangesAreReadCheckedAndWrittenBack) {
  const Config d = parseConfig(kValid, "test.yaml");
  EXPECT_DOUBLE_EQ(d.imu.accel_range, 300.0);
  EXPECT_DOUBLE_EQ(d.imu.gyro_range, 40.0);
  EXPECT_EQ(configToYaml(d).find("_range"), std::string::npos);  // defaults are not written
  const Config w = parseConfig(
      replace(kValid, "  accelerometer_random_walk: 3.0e-3", "  accelerometer_random_walk: 3.0e-3\n  accelerometer_range: 600\n  gyroscope_range: 70"),
      "wide.yaml");
  EXPECT_DOUBLE_EQ(w.imu.accel_range, 600.0);
  EXPECT_DOUBLE_EQ(w.imu.gyro_range, 70.0);
  const Config back = parseConfig(configToYaml(w), "roundtrip.yaml");
  EXPECT_DOUBLE_EQ(back.imu.accel_range, 600.0);
  EXPECT_DOUBLE_EQ(back.imu.gyro_range, 70.0);
  const std::string msg = errorOf(replace(kValid, "  accelerometer_random_walk: 3.0e-3", "  accelerometer_random_walk: 3.0e-3\n  gyroscope_range: 0"));
  EXPECT_NE(msg.find("imu.gyroscope_range"), std::string::npos) << msg;
  // What is not a measurement, and why: per axis, at the limit still one (a saturated sensor
  // reads its full scale), the first offending axis named.
  const ImuConfig& imu = d.imu;
  EXPECT_EQ(imu.implausible(Vec3(0, 40, 0), Vec3(-300, 0, 9.81)), "");
  EXPECT_EQ(imu.implausible(Vec3(0, 0, 0), Vec3(0, 0, 300.5)), "a_z = 300.5 m/s^2 beyond imu.accelerometer_range 300");
  EXPECT_EQ(imu.implausible(Vec3(-40.5, 0, 0), Vec3(0, 0, 9.81)), "w_x = -40.5 rad/s beyond imu.gyroscope_range 40");
  EXPECT_EQ(imu.implausible(Vec3(0, std::nan(""), 0), Vec3(1e9, 0, 0)), "w_y is not finite");
}

TEST(Config, SyntaxErrorGivesLine) {
  const std::string msg = errorOf("cameras:\n  - name: [unclosed\nimu: {}\n");
  EXPECT_NE(msg.find("test.yaml:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("YAML syntax error"), std::string::npos) << msg;
  EXPECT_THROW(loadConfig("/nonexistent/mcvio.yaml"), Error);
}

TEST(Config, SaveAndLoadFile) {
  const auto dir = test::tempDir("config_file");
  const Config a = parseConfig(kValid, "test.yaml");
  saveConfig(a, dir / "sub" / "mcvio.yaml");
  const Config b = loadConfig(dir / "sub" / "mcvio.yaml");
  EXPECT_EQ(b.cameras.size(), 2u);
  EXPECT_EQ(b.source, (dir / "sub" / "mcvio.yaml").string());
  std::filesystem::remove_all(dir);
}

namespace {

std::string settingsErrorOf(const Config& base, const std::vector<std::string>& set) {
  try {
    withSettings(base, set);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Config, SettingsChangeTheirKeysAndNothingElse) {
  const Config base = parseConfig(kValid, "dir/test.yaml");
  const Config none = withSettings(base, {});
  EXPECT_EQ(configToYaml(none), configToYaml(base));
  const Config c = withSettings(
      base, {"estimator.window_size=12", "initializer.min_parallax_px=25.5", "cameras[1].time_offset_s=-0.002",
             "cameras[0].intrinsics=[460, 459, 367, 248]", "estimator.camera_weights=false"});
  EXPECT_EQ(c.estimator.window_size, 12);
  EXPECT_EQ(c.initializer.min_parallax_px, 25.5);
  EXPECT_EQ(c.cameras[1].time_offset_s, -0.002);
  EXPECT_EQ(c.cameras[0].intrinsics, (std::vector<double>{460, 459, 367, 248}));
  EXPECT_FALSE(c.estimator.camera_weights);
  EXPECT_EQ(c.source, "dir/test.yaml");  // a mask stays relative to the config file
  // Every other key as it was: set back to the base's values, the configs write alike. The
  // base goes through its text as a file would, so a camera's rotation comes back through its
  // quaternion, to the last bit or two (WriteReadRoundTrip's 1e-15).
  Config back = c;
  for (std::size_t i = 0; i < base.cameras.size(); ++i) {
    EXPECT_LT((c.cameras[i].T_body_cam.matrix() - base.cameras[i].T_body_cam.matrix()).norm(), 1e-15);
    back.cameras[i].T_body_cam = base.cameras[i].T_body_cam;
  }
  back.estimator.window_size = base.estimator.window_size;
  back.initializer.min_parallax_px = base.initializer.min_parallax_px;
  back.cameras[1].time_offset_s = base.cameras[1].time_offset_s;
  back.cameras[0].intrinsics = base.cameras[0].intrinsics;
  back.estimator.camera_weights = base.estimator.camera_weights;
  EXPECT_EQ(configToYaml(back), configToYaml(base));
  // A later setting of the same key wins, as a later line of a file cannot (it would be a
  // duplicate key): the settings are applied in order.
  EXPECT_EQ(withSettings(base, {"estimator.window_size=12", "estimator.window_size=9"}).estimator.window_size, 9);
}

TEST(Config, ASettingOfTheProfileSetsTheKeysItImplies) {
  const Config base = parseConfig(kValid, "test.yaml");
  const Config fast = withSettings(base, {"frontend.profile=fast"});
  EXPECT_FALSE(fast.frontend.anchor_refinement);
  EXPECT_EQ(fast.frontend.fb_level, 1);
  EXPECT_EQ(fast.frontend.max_features, 120);  // the file's own key stays
  // A fast config is written as its profile, so that setting it back restores its keys.
  const std::string yaml = configToYaml(fast);
  EXPECT_NE(yaml.find("profile: fast"), std::string::npos) << yaml;
  EXPECT_EQ(yaml.find("anchor_refinement"), std::string::npos) << yaml;
  EXPECT_EQ(yaml.find("fb_level"), std::string::npos) << yaml;
  const Config accurate = withSettings(fast, {"frontend.profile=accurate"});
  EXPECT_TRUE(accurate.frontend.anchor_refinement);
  EXPECT_EQ(accurate.frontend.fb_level, 0);
  // A key that departs from its profile is still written, and read back over it.
  const Config mixed = withSettings(base, {"frontend.profile=fast", "frontend.fb_level=0"});
  EXPECT_EQ(mixed.frontend.fb_level, 0);
  const Config mixed_back = parseConfig(configToYaml(mixed), "roundtrip.yaml");
  EXPECT_EQ(mixed_back.frontend.fb_level, 0);
  EXPECT_FALSE(mixed_back.frontend.anchor_refinement);
}

TEST(Config, ABadSettingIsNamed) {
  const Config base = parseConfig(kValid, "test.yaml");
  auto expectNamed = [&](const std::string& setting, const std::string& says) {
    const std::string msg = settingsErrorOf(base, {"estimator.window_size=12", setting});
    EXPECT_NE(msg.find("--set " + setting), std::string::npos) << msg;
    EXPECT_NE(msg.find(says), std::string::npos) << msg;
    EXPECT_EQ(msg.find("line"), std::string::npos) << msg;  // no line of a file the user never wrote
  };
  expectNamed("estimator.windw_size=10", "key 'estimator.windw_size': unknown key (known here:");
  expectNamed("estimatr.window_size=10", "key 'estimatr': unknown key");
  expectNamed("frontend.max_features=many", "key 'frontend.max_features': expected an integer, got 'many'");
  expectNamed("cameras[2].rate_hz=10", "cameras[2]: the list has 2 element(s)");
  expectNamed("cameras[x].rate_hz=10", "an index is written key[N]");
  expectNamed("imu.rate_hz.x=1", "not a map of keys");
  expectNamed("estimator..window_size=1", "empty step");
  expectNamed("estimator.window_size", "expected KEY=VALUE");
  expectNamed("=3", "expected KEY=VALUE");
  expectNamed("estimator.window_size=[1", "the value is not YAML");
  // The values' cross-checks run once all are set: a range moved in two settings is fine,
  // and one left inverted names the key and every setting.
  const Config moved = withSettings(base, {"estimator.min_depth_m=150", "estimator.max_depth_m=300"});
  EXPECT_EQ(moved.estimator.min_depth_m, 150.0);
  const std::string msg = settingsErrorOf(base, {"estimator.min_depth_m=150"});
  EXPECT_NE(msg.find("test.yaml with --set estimator.min_depth_m=150"), std::string::npos) << msg;
  EXPECT_NE(msg.find("estimator.max_depth_m"), std::string::npos) << msg;
}

TEST(Config, TheLoopBlockIsReadCheckedAndWrittenBack) {
  const Config d = parseConfig(kValid, "test.yaml");
  EXPECT_TRUE(d.loop.enable);
  EXPECT_EQ(configToYaml(d).find("loop:"), std::string::npos) << "defaults are not written";
  const Config c = withSettings(d, {"loop.enable=false", "loop.min_inliers=30", "loop.search_radius_m=4"});
  EXPECT_FALSE(c.loop.enable);
  EXPECT_EQ(c.loop.min_inliers, 30);
  const Config back = parseConfig(configToYaml(c), "roundtrip.yaml");
  EXPECT_FALSE(back.loop.enable);
  EXPECT_EQ(back.loop.min_inliers, 30);
  EXPECT_DOUBLE_EQ(back.loop.search_radius_m, 4.0);
  std::string msg = errorOf(std::string(kValid) + "loop:\n  min_inlier: 30\n");
  EXPECT_NE(msg.find("loop.min_inlier"), std::string::npos) << msg;
  msg = errorOf(std::string(kValid) + "loop:\n  min_inliers: 2\n");
  EXPECT_NE(msg.find("loop.min_inliers"), std::string::npos) << msg;
  msg = errorOf(std::string(kValid) + "loop:\n  match_ratio: 1.5\n");
  EXPECT_NE(msg.find("loop.match_ratio"), std::string::npos) << msg;
  msg = errorOf(std::string(kValid) + "loop:\n  loop_sigma_m: .nan\n");
  EXPECT_NE(msg.find("loop.loop_sigma_m"), std::string::npos) << msg;
}
