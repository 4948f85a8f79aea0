#include <gtest/gtest.h>

#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "test_support.hpp"

using namespace mcvio;

namespace {

void expectSameCamera(const CameraConfig& a, const CameraConfig& b, double tol) {
  EXPECT_EQ(a.model, b.model);
  ASSERT_EQ(a.intrinsics.size(), b.intrinsics.size());
  for (std::size_t i = 0; i < a.intrinsics.size(); ++i) EXPECT_NEAR(a.intrinsics[i], b.intrinsics[i], tol);
  ASSERT_EQ(a.distortion.size(), b.distortion.size());
  for (std::size_t i = 0; i < a.distortion.size(); ++i) EXPECT_NEAR(a.distortion[i], b.distortion[i], tol);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_LT((a.T_body_cam.matrix() - b.T_body_cam.matrix()).norm(), 1e-9);
}

}  // namespace

TEST(ImportEuroc, SensorYamlOfRealV101) {
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  const Config c = importEurocDataset(dir);
  ASSERT_EQ(c.cameras.size(), 2u);
  EXPECT_EQ(c.cameras[0].name, "cam0");
  EXPECT_EQ(c.cameras[1].folder, "cam1");
  EXPECT_EQ(c.cameras[0].model, CameraModelType::PinholeRadtan);
  EXPECT_EQ(c.cameras[0].intrinsics, (std::vector<double>{458.654, 457.296, 367.215, 248.375}));
  EXPECT_EQ(c.cameras[0].width, 752);
  EXPECT_DOUBLE_EQ(c.cameras[0].rate_hz, 20.0);
  EXPECT_NEAR(c.cameras[0].T_body_cam.p().x(), -0.0216401454975, 1e-12);
  EXPECT_DOUBLE_EQ(c.imu.gyro_noise_density, 1.6968e-04);
  EXPECT_DOUBLE_EQ(c.imu.accel_random_walk, 3.0e-3);
  EXPECT_DOUBLE_EQ(c.imu.rate_hz, 200.0);
  // The two cameras are a stereo pair ~11 cm apart along the body's y axis.
  EXPECT_NEAR((c.cameras[0].T_body_cam.p() - c.cameras[1].T_body_cam.p()).norm(), 0.110, 0.002);
}

TEST(ImportEuroc, AFolderThatIsNoDatasetSaysWhatItLacks) {
  // An empty folder (a wrong path one level off, an unpacked archive's parent): the folder and
  // the layout it lacks are named, not some file inside a layout it never had.
  const auto dir = test::tempDir("not_a_dataset");
  try {
    configForDataset(dir, std::nullopt);
    FAIL();
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(dir.string() + ": not a dataset: no mcvio.yaml, and no mav0/imu0"), std::string::npos) << msg;
  }
}

TEST(ImportKalibr, EurocAgreesWithSensorYaml) {
  MCVIO_REQUIRE_SHARED(chain, "calib/kalibr/euroc_mav/kalibr_imucam_chain.yaml");
  MCVIO_REQUIRE_SHARED(imu, "calib/kalibr/euroc_mav/kalibr_imu_chain.yaml");
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  const Config k = importKalibr(chain, imu);
  const Config e = importEurocDataset(dir);
  ASSERT_EQ(k.cameras.size(), 2u);
  expectSameCamera(k.cameras[0], e.cameras[0], 1e-12);
  expectSameCamera(k.cameras[1], e.cameras[1], 1e-12);
  EXPECT_EQ(k.cameras[0].topic, "/cam0/image_raw");
  EXPECT_DOUBLE_EQ(k.imu.gyro_noise_density, e.imu.gyro_noise_density);
  EXPECT_DOUBLE_EQ(k.imu.accel_noise_density, e.imu.accel_noise_density);
  EXPECT_DOUBLE_EQ(k.imu.rate_hz, 200.0);
  EXPECT_EQ(detectCalibrationFormat(chain), CalibrationFormat::Kalibr);
}

TEST(ImportKalibr, TumViAndUzhFpvFisheyes) {
  MCVIO_REQUIRE_SHARED(tum, "calib/kalibr/tum_vi/kalibr_imucam_chain.yaml");
  MCVIO_REQUIRE_SHARED(tum_imu, "calib/kalibr/tum_vi/kalibr_imu_chain.yaml");
  MCVIO_REQUIRE_SHARED(uzh, "calib/kalibr/uzhfpv_indoor/kalibr_imucam_chain.yaml");
  MCVIO_REQUIRE_SHARED(uzh_imu, "calib/kalibr/uzhfpv_indoor/kalibr_imu_chain.yaml");
  const Config t = importKalibr(tum, tum_imu);
  ASSERT_EQ(t.cameras.size(), 2u);
  EXPECT_EQ(t.cameras[0].model, CameraModelType::KannalaBrandt);
  EXPECT_EQ(t.cameras[0].width, 512);
  EXPECT_NEAR(t.cameras[0].distortion[0], 0.0034823894022493434, 1e-18);
  // T_cam_imu is inverted: the position of the camera in the IMU frame is -R^T t.
  const Mat3 R_cam_imu = t.cameras[0].T_body_cam.R().transpose();
  const Vec3 t_cam_imu(0.04727988224914392, -0.047443232143367084, -0.0681999605066297);
  EXPECT_LT((t.cameras[0].T_body_cam.p() + R_cam_imu.transpose() * t_cam_imu).norm(), 1e-12);
  const Config u = importKalibr(uzh, uzh_imu);
  ASSERT_EQ(u.cameras.size(), 2u);
  EXPECT_EQ(u.cameras[1].model, CameraModelType::KannalaBrandt);
  EXPECT_NEAR(u.cameras[0].time_offset_s, -0.016684572091862235, 1e-15);
  EXPECT_EQ(u.cameras[0].topic, "/snappy_cam/stereo_l");
}

TEST(ImportKalibr, WithoutImuFileSaysSo) {
  MCVIO_REQUIRE_SHARED(chain, "calib/kalibr/euroc_mav/kalibr_imucam_chain.yaml");
  try {
    importKalibr(chain, std::nullopt);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--imu"), std::string::npos) << e.what();
  }
}

TEST(ImportBasalt, DoubleSphereEuroc) {
  MCVIO_REQUIRE_SHARED(json, "calib/basalt/euroc_ds_calib.json");
  MCVIO_REQUIRE_SHARED(chain, "calib/kalibr/euroc_mav/kalibr_imucam_chain.yaml");
  MCVIO_REQUIRE_SHARED(imu, "calib/kalibr/euroc_mav/kalibr_imu_chain.yaml");
  const Config b = importBasalt(json);
  ASSERT_EQ(b.cameras.size(), 2u);
  EXPECT_EQ(b.cameras[0].model, CameraModelType::DoubleSphere);
  EXPECT_NEAR(b.cameras[0].intrinsics[4], -0.2409573942178872, 1e-15);  // xi
  EXPECT_NEAR(b.cameras[0].intrinsics[5], 0.566996899163044, 1e-15);    // alpha
  EXPECT_DOUBLE_EQ(b.imu.gyro_noise_density, 0.000282);
  EXPECT_EQ(detectCalibrationFormat(json), CalibrationFormat::Basalt);
  // Same physical rig as Kalibr's EuRoC calibration, calibrated independently: the
  // extrinsics agree to calibration accuracy (< 1 degree, < 1 cm).
  const Config k = importKalibr(chain, imu);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(quat::angularDistance(b.cameras[i].T_body_cam.q(), k.cameras[i].T_body_cam.q()), 1.0 * M_PI / 180);
    EXPECT_LT((b.cameras[i].T_body_cam.p() - k.cameras[i].T_body_cam.p()).norm(), 0.01);
  }
  // And the two models image the same rays alike away from the border: the DS model
  // reprojects a ray through Kalibr's radtan pixel to within a few pixels.
  const auto ds = b.cameras[0].makeModel();
  const auto rt = k.cameras[0].makeModel();
  const Vec3 ray = rt->unproject(Vec2(376, 240)).value();
  EXPECT_LT((ds->project(ray).value() - Vec2(376, 240)).norm(), 3.0);
}

TEST(ImportBasalt, AMissingKeyOrAWrongValueIsNamedByItsPath) {
  // A basalt calibration written by the test itself (one pinhole camera), then broken: each
  // error names the JSON path, where nlohmann's own message ("key 'fx' not found", "type must
  // be number") named nothing.
  const auto dir = test::tempDir("basalt_errors");
  auto write = [&](const std::string& qw, const std::string& fx, const std::string& res) {
    test::writeFile(dir / "c.json",
                    R"({"value0": {"T_imu_cam": [{"px": 0.1, "py": 0, "pz": 0, "qx": 0, "qy": 0, "qz": 0, "qw": )" + qw +
                        R"(}], "intrinsics": [{"camera_type": "pinhole", "intrinsics": {)" + fx +
                        R"("fy": 450, "cx": 376, "cy": 240}}], "resolution": [)" + res +
                        R"(], "imu_update_rate": 200, "accel_noise_std": [0.016], "gyro_noise_std": [0.00028],
                        "accel_bias_std": [0.001], "gyro_bias_std": [0.0001]}})");
    return dir / "c.json";
  };
  auto error = [&](const std::filesystem::path& p) {
    try {
      importBasalt(p);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(importBasalt(write("1", "\"fx\": 450, ", "[752, 480]")).cameras.at(0).width, 752);
  std::string m = error(write("1", "", "[752, 480]"));
  EXPECT_NE(m.find("key 'value0.intrinsics[0].intrinsics.fx': missing key"), std::string::npos) << m;
  m = error(write("\"one\"", "\"fx\": 450, ", "[752, 480]"));
  EXPECT_NE(m.find("key 'value0.T_imu_cam[0].qw': expected a number, got string \"one\""), std::string::npos) << m;
  m = error(write("2", "\"fx\": 450, ", "[752, 480]"));
  EXPECT_NE(m.find("key 'value0.T_imu_cam[0]': quaternion norm 2.000000 is not 1"), std::string::npos) << m;
  m = error(write("1", "\"fx\": 450, ", "[752]"));
  EXPECT_NE(m.find("key 'value0.resolution[0][1]': missing (the list is too short)"), std::string::npos) << m;
  std::filesystem::remove_all(dir);
}

TEST(ImportBasalt, Kb4AndEucm) {
  MCVIO_REQUIRE_SHARED(kb, "calib/basalt/t265_kb4_calib.json");
  MCVIO_REQUIRE_SHARED(eucm, "calib/basalt/euroc_eucm_calib.json");
  const Config t = importBasalt(kb);
  EXPECT_EQ(t.cameras[0].model, CameraModelType::KannalaBrandt);
  EXPECT_EQ(t.cameras[0].width, 848);
  EXPECT_EQ(importBasalt(eucm).cameras[1].model, CameraModelType::Eucm);
}

TEST(ImportVins, MonoInlineCameraAgreesWithSensorYaml) {
  const auto path = test::testData("vins/euroc_mono.yaml");
  EXPECT_EQ(detectCalibrationFormat(path), CalibrationFormat::Vins);
  const Config v = importVins(path);
  ASSERT_EQ(v.cameras.size(), 1u);
  EXPECT_EQ(v.cameras[0].topic, "/cam0/image_raw");
  EXPECT_DOUBLE_EQ(v.imu.accel_noise_density, 0.08);
  EXPECT_DOUBLE_EQ(v.imu.gravity_magnitude, 9.81007);
  EXPECT_EQ(v.frontend.max_features, 150);
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  expectSameCamera(v.cameras[0], importEurocDataset(dir).cameras[0], 1e-12);
}

TEST(ImportVins, FusionStyleWithCamodocalFiles) {
  const Config v = importVins(test::testData("vins/fusion_multi.yaml"));
  ASSERT_EQ(v.cameras.size(), 3u);
  EXPECT_EQ(v.cameras[0].model, CameraModelType::PinholeRadtan);
  // camodocal's KANNALA_BRANDT k2..k5 are mcvio's k1..k4.
  EXPECT_EQ(v.cameras[1].model, CameraModelType::KannalaBrandt);
  EXPECT_DOUBLE_EQ(v.cameras[1].distortion[0], 0.0034823894022493434);
  EXPECT_DOUBLE_EQ(v.cameras[1].intrinsics[0], 190.97847715128717);
  EXPECT_EQ(v.cameras[2].model, CameraModelType::Mei);
  EXPECT_EQ(v.cameras[2].intrinsics, (std::vector<double>{1.2, 600, 600, 640, 512}));
  EXPECT_EQ(v.cameras[2].topic, "/cam2/image_raw");
  EXPECT_LT((v.cameras[1].T_body_cam.p() - Vec3(0, 0.1, 0)).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(v.cameras[0].time_offset_s, 0.002);
}

TEST(ImportVins, MissingCameraFileAndUnsupportedModel) {
  const auto dir = test::tempDir("vins_bad");
  test::writeFile(dir / "cfg.yaml", "%YAML:1.0\nnum_of_cam: 1\ncam0_calib: \"nope.yaml\"\nacc_n: 1\ngyr_n: 1\nacc_w: 1\ngyr_w: 1\n");
  try {
    importVins(dir / "cfg.yaml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nope.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cam0_calib"), std::string::npos) << e.what();
  }
  test::writeFile(dir / "s.yaml", "%YAML:1.0\nmodel_type: SCARAMUZZA\nimage_width: 10\nimage_height: 10\n");
  try {
    importVins(dir / "s.yaml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("SCARAMUZZA"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(ImportCalibration, AFileOfOptionsAloneSaysToUseSet) {
  const auto dir = mcvio::test::tempDir("options_only");
  mcvio::test::writeFile(dir / "tuning.yaml", "estimator:\n  window_size: 12\n");
  try {
    importCalibration(dir / "tuning.yaml");
    ADD_FAILURE() << "an options-only file was taken for a calibration";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("tuning.yaml"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--set KEY=VALUE"), std::string::npos) << msg;
  }
  std::filesystem::remove_all(dir);
}
