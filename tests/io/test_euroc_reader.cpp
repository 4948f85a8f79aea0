#include <gtest/gtest.h>

#include <fstream>
#include <functional>

#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "test_support.hpp"

using namespace mcvio;
namespace fs = std::filesystem;

namespace {

// A tiny two-camera EuRoC folder written by the test itself.
struct TinyDataset {
  fs::path root;
  explicit TinyDataset(const std::string& name) : root(test::tempDir(name)) {
    const std::string cam_yaml =
        "T_BS:\n  cols: 4\n  rows: 4\n  data: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
        "rate_hz: 20\nresolution: [32, 24]\ncamera_model: pinhole\nintrinsics: [30, 30, 16, 12]\n"
        "distortion_model: radial-tangential\ndistortion_coefficients: [0, 0, 0, 0]\n";
    test::writeFile(root / "mav0/cam0/sensor.yaml", cam_yaml);
    test::writeFile(root / "mav0/cam1/sensor.yaml", cam_yaml);
    test::writeFile(root / "mav0/imu0/sensor.yaml",
                    "rate_hz: 200\ngyroscope_noise_density: 1e-4\ngyroscope_random_walk: 1e-5\n"
                    "accelerometer_noise_density: 1e-3\naccelerometer_random_walk: 1e-3\n");
    std::string imu = "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n";
    for (int i = 0; i <= 40; ++i) imu += std::to_string(1000000000LL + i * 5000000LL) + ",0,0,0,0,0,9.81\n";
    test::writeFile(root / "mav0/imu0/data.csv", imu);
    for (int cam = 0; cam < 2; ++cam) {
      std::string csv = "#timestamp [ns],filename\n";
      for (int i = 0; i < 4; ++i) {
        // cam1 runs 0.5 ms behind cam0: still the same frame.
        const long long t = 1000000000LL + i * 50000000LL + cam * 500000LL;
        csv += std::to_string(t) + "," + std::to_string(t) + ".png\n";
        writePng(root / ("mav0/cam" + std::to_string(cam)) / "data" / (std::to_string(t) + ".png"), ImageU8(32, 24, 10 * i));
      }
      test::writeFile(root / ("mav0/cam" + std::to_string(cam)) / "data.csv", csv);
    }
  }
  ~TinyDataset() { fs::remove_all(root); }
  Config config() const { return importEurocDataset(root); }
  void rewrite(const std::string& rel, const std::string& text) const { test::writeFile(root / rel, text); }
  std::string errorOpening() const {
    try {
      EurocDataset::open(root, config());
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }
};

}  // namespace

TEST(EurocReader, RealV101PairsStereoAndNamesMissingFiles) {
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  const Config cfg = importEurocDataset(dir);
  const EurocDataset ds = EurocDataset::open(dir, cfg);
  ASSERT_EQ(ds.cameras().size(), 2u);
  EXPECT_EQ(ds.listedImages(0), 95u);
  EXPECT_EQ(ds.listedImages(1), 99u);
  ASSERT_EQ(ds.missingImages().size(), 4u);
  ASSERT_EQ(ds.warnings().size(), 1u);
  for (const auto& m : ds.missingImages()) {
    EXPECT_EQ(m.rfind("cam1/data/", 0), 0u) << m;
    EXPECT_NE(ds.warnings()[0].find(m), std::string::npos) << "warning does not name " << m;
  }
  // 95 + 95 images, each frame holding both cameras.
  ASSERT_EQ(ds.frames().size(), 95u);
  for (const auto& f : ds.frames()) {
    ASSERT_EQ(f.count(), 2);
    EXPECT_EQ(f.images[0]->t, f.images[1]->t);
  }
  EXPECT_EQ(ds.imu().size(), 29120u);
  for (std::size_t i = 1; i < ds.imu().size(); ++i) ASSERT_GT(ds.imu()[i].t, ds.imu()[i - 1].t);
  EXPECT_NEAR(ds.imu().front().accel.x(), 9.0874956666666655, 1e-12);
  EXPECT_EQ(ds.groundTruth().size(), 2895u);
  EXPECT_NEAR(ds.groundTruth().front().T_world_body.p().x(), 0.878895, 1e-12);
  EXPECT_NEAR(ds.groundTruth().front().bias_accel.z(), 0.0309774, 1e-12);
  const auto img = ds.frames().front().images[0]->image.get();
  EXPECT_EQ(img->width, 752);
  EXPECT_EQ(img->height, 480);
  // The merged stream is ordered, IMU first at equal stamps.
  const auto events = ds.events();
  EXPECT_EQ(events.size(), 29120u + 95u);
  for (std::size_t i = 1; i < events.size(); ++i) ASSERT_LE(eventTime(events[i - 1]), eventTime(events[i]));
}

TEST(EurocReader, FramesOffTheImuGridWaitForTheSampleThatCoversThem) {
  // The IMU 2 ms off the cameras' grid (samples at 1.002, 1.007, ... s; frames at 1.000,
  // 1.050, ...): in time order a frame follows the sample before it, and no gyro integration
  // reaches the image; held back, it follows the first sample at or after its time.
  TinyDataset d("euroc_offgrid");
  std::string imu = "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n";
  for (int i = 0; i <= 40; ++i) imu += std::to_string(1002000000LL + i * 5000000LL) + ",0,0,0,0,0,9.81\n";
  d.rewrite("mav0/imu0/data.csv", imu);
  const EurocDataset ds = EurocDataset::open(d.root, d.config());
  ASSERT_EQ(ds.frames().size(), 4u);
  for (const auto order : {EurocDataset::EventOrder::Time, EurocDataset::EventOrder::ImuCoversFrames}) {
    const auto events = ds.events(order);
    ASSERT_EQ(events.size(), 41u + 4u);
    Timestamp last_imu = 0;
    std::size_t frames = 0, samples = 0;
    for (const auto& e : events) {
      if (const auto* s = std::get_if<ImuSample>(&e)) {
        EXPECT_GT(s->t, last_imu);  // each source keeps its own order
        last_imu = s->t;
        ++samples;
        continue;
      }
      const Timestamp t = std::get<MultiCameraFrame>(e).t;
      EXPECT_EQ(t, ds.frames()[frames++].t);
      if (order == EurocDataset::EventOrder::Time) {
        EXPECT_LT(last_imu, t);  // the sample before it (none before the first frame)
        if (last_imu > 0) {
          EXPECT_LT(t - last_imu, fromMillis(5));
        }
      } else {
        EXPECT_GE(last_imu, t);  // the sample that covers it, no later one
        EXPECT_LT(last_imu - t, fromMillis(5));
      }
    }
    EXPECT_EQ(frames, 4u);
    EXPECT_EQ(samples, 41u);
  }
  // On the grid (the tiny dataset as written) both orders are the same.
  TinyDataset g("euroc_ongrid");
  const EurocDataset on = EurocDataset::open(g.root, g.config());
  const auto a = on.events(), b = on.events(EurocDataset::EventOrder::ImuCoversFrames);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].index(), b[i].index()) << i;
}

TEST(EurocReader, CameraSubset) {
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  EurocReaderOptions opt;
  opt.cameras = {1};
  const EurocDataset ds = EurocDataset::open(dir, importEurocDataset(dir), opt);
  EXPECT_EQ(ds.frames().size(), 95u);
  EXPECT_EQ(ds.frames()[0].images[0]->camera, 1);
  opt.cameras = {2};
  EXPECT_THROW(EurocDataset::open(dir, importEurocDataset(dir), opt), Error);
}

TEST(EurocReader, GroupsCamerasWithinTolerance) {
  TinyDataset d("euroc_tiny");
  const EurocDataset ds = EurocDataset::open(d.root, d.config());
  ASSERT_EQ(ds.frames().size(), 4u);
  EXPECT_EQ(ds.frames()[1].count(), 2);
  EXPECT_EQ(ds.frames()[1].images[0]->image.get()->at(3, 3), 10);
  EurocReaderOptions tight;
  tight.sync_tolerance = fromMillis(0.1);
  EXPECT_EQ(EurocDataset::open(d.root, d.config(), tight).frames().size(), 8u);
}

TEST(EurocReader, TruncatedCsvLine) {
  TinyDataset d("euroc_trunc");
  d.rewrite("mav0/imu0/data.csv", "#t,w,w,w,a,a,a\n1000000000,0,0,0,0,0,9.81\n1005000000,0,0\n");
  const std::string msg = d.errorOpening();
  EXPECT_NE(msg.find("imu0/data.csv:3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
}

TEST(EurocReader, TimestampGoingBackwards) {
  TinyDataset d("euroc_back");
  d.rewrite("mav0/imu0/data.csv", "#t\n1000000000,0,0,0,0,0,9.81\n1005000000,0,0,0,0,0,9.81\n1004000000,0,0,0,0,0,9.81\n");
  std::string msg = d.errorOpening();
  EXPECT_NE(msg.find("imu0/data.csv:4"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1.004000000"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not after"), std::string::npos) << msg;
}

TEST(EurocReader, NonNumericField) {
  TinyDataset d("euroc_nan");
  d.rewrite("mav0/imu0/data.csv", "#t\n1000000000,0,0,0,0,zero,9.81\n");
  std::string msg = d.errorOpening();
  EXPECT_NE(msg.find("imu0/data.csv:2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'zero' is not a number"), std::string::npos) << msg;
  d.rewrite("mav0/imu0/data.csv", "#t\n1000000000,0,0,0,0,nan,9.81\n");
  msg = d.errorOpening();
  EXPECT_NE(msg.find("not finite"), std::string::npos) << msg;
  d.rewrite("mav0/imu0/data.csv", "#t\n1000000000,0,0,0,0,0,9.81\n");
  d.rewrite("mav0/cam0/data.csv", "#t,f\n12x4,a.png\n");
  msg = d.errorOpening();
  EXPECT_NE(msg.find("cam0/data.csv:2"), std::string::npos) << msg;
}

TEST(EurocReader, MissingAndTruncatedImages) {
  TinyDataset d("euroc_missing");
  fs::remove(d.root / "mav0/cam0/data/1050000000.png");
  const EurocDataset ds = EurocDataset::open(d.root, d.config());
  ASSERT_EQ(ds.missingImages().size(), 1u);
  EXPECT_EQ(ds.missingImages()[0], "cam0/data/1050000000.png");
  EXPECT_FALSE(ds.frames()[1].images[0].has_value());
  EXPECT_TRUE(ds.frames()[1].images[1].has_value());
  // Cut a PNG in half: decoding it is an error naming the file, not a grey image.
  const fs::path png = d.root / "mav0/cam1/data/1100500000.png";
  const auto size = fs::file_size(png);
  fs::resize_file(png, size / 2);
  const auto& img = ds.frames()[2].images[1]->image;
  try {
    img.get();
    FAIL() << "truncated PNG decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("1100500000.png"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  EXPECT_THROW(readImageGray(d.root / "none.png"), Error);
  // An empty file (a copy that never happened) says so.
  const fs::path empty = d.root / "mav0/cam1/data/1150500000.png";
  fs::resize_file(empty, 0);
  try {
    ds.frames()[3].images[1]->image.get();
    FAIL() << "empty image decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("1150500000.png"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("empty image"), std::string::npos) << e.what();
  }
}

TEST(EurocReader, AnImageNotOfTheCalibratedSizeIsAnErrorNamingIt) {
  // The tiny cameras are calibrated for 32 x 24; one image written at 16 x 12 (a camera
  // re-configured mid-recording, a wrong folder copied in).
  TinyDataset d("euroc_wrong_size");
  writePng(d.root / "mav0/cam1/data/1050500000.png", ImageU8(16, 12, 7));
  const Config cfg = d.config();
  const EurocDataset ds = EurocDataset::open(d.root, cfg);
  EXPECT_EQ(decodeCalibratedImage(*ds.frames()[0].images[1], cfg.cameras[1])->width, 32);
  try {
    decodeCalibratedImage(*ds.frames()[1].images[1], cfg.cameras[1]);
    FAIL() << "a 16x12 image passed for a 32x24 camera";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("1050500000.png"), std::string::npos) << m;
    EXPECT_NE(m.find("image is 16x12, camera 'cam1' is calibrated for 32x24"), std::string::npos) << m;
  }
}

TEST(EurocReader, ManyMissingImagesAreCountedAndTheFirstNamed) {
  // A camera folder whose images are gone: the warning counts them all and names the first
  // ten (thousands of names in one log line help nobody); missingImages() keeps every one.
  TinyDataset d("euroc_many_missing");
  std::string csv = "#timestamp [ns],filename\n";
  for (int i = 0; i < 4; ++i) {
    const long long t = 1000000000LL + i * 50000000LL;
    csv += std::to_string(t) + "," + std::to_string(t) + ".png\n";
  }
  for (int i = 0; i < 13; ++i) csv += std::to_string(1200000000LL + i * 1000000LL) + ",gone" + std::to_string(i) + ".png\n";
  d.rewrite("mav0/cam0/data.csv", csv);
  const EurocDataset ds = EurocDataset::open(d.root, d.config());
  ASSERT_EQ(ds.missingImages().size(), 13u);
  ASSERT_EQ(ds.warnings().size(), 1u);
  const std::string& w = ds.warnings()[0];
  EXPECT_NE(w.find("lists 13 image(s) that do not exist"), std::string::npos) << w;
  for (int i = 0; i < 10; ++i) EXPECT_NE(w.find("cam0/data/gone" + std::to_string(i) + ".png"), std::string::npos) << i << ": " << w;
  EXPECT_EQ(w.find("gone10.png"), std::string::npos) << w;
  EXPECT_NE(w.find("and 3 more"), std::string::npos) << w;
  EXPECT_EQ(ds.missingImages().back(), "cam0/data/gone12.png");
}

// The tiny dataset's IMU: 41 samples every 5 ms from t = 1 s; `keep` chooses which are written
// and `row` may rewrite one.
static std::string tinyImu(const std::function<bool(int)>& keep, const std::function<std::string(int)>& row = {}) {
  std::string imu = "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n";
  for (int i = 0; i <= 40; ++i)
    if (keep(i)) imu += row && !row(i).empty() ? row(i) : std::to_string(1000000000LL + i * 5000000LL) + ",0,0,0,0,0,9.81\n";
  return imu;
}

TEST(EurocReader, AnImuSampleBeyondTheSensorsRangeIsDroppedAndNamed) {
  // A bit flip (a_x = 1e9) and a gyro rate beyond any MEMS gyro's full scale: each is one bad
  // row, dropped with its line named, instead of being integrated into kilometres of drift.
  TinyDataset d("euroc_imu_glitch");
  d.rewrite("mav0/imu0/data.csv", tinyImu([](int) { return true; }, [](int i) -> std::string {
              if (i == 20) return "1100000000,0,0,0,1e9,0,9.81\n";
              if (i == 30) return "1150000000,0,-41,0,0,0,9.81\n";
              return "";
            }));
  const EurocDataset ds = EurocDataset::open(d.root, d.config());
  ASSERT_EQ(ds.imu().size(), 39u);
  for (const auto& s : ds.imu()) EXPECT_TRUE(s.t != 1100000000LL && s.t != 1150000000LL) << s.t;
  ASSERT_EQ(ds.warnings().size(), 1u);
  const std::string& w = ds.warnings()[0];
  EXPECT_NE(w.find("2 IMU sample(s) beyond the sensor's range dropped"), std::string::npos) << w;
  // Line 22 is sample 20 (a header line, then sample 0 on line 2).
  EXPECT_NE(w.find("imu0/data.csv: 2 IMU sample(s) beyond the sensor's range dropped: "
                   "line 22 (a_x = 1e+09 m/s^2 beyond imu.accelerometer_range 300)"),
            std::string::npos)
      << w;
  EXPECT_NE(w.find("; line 32 (w_y = -41 rad/s beyond imu.gyroscope_range 40)"), std::string::npos) << w;
  // A sensor with a wider range says so in the config, and the same rows are kept.
  Config wide = d.config();
  wide.imu.accel_range = 2e9;
  wide.imu.gyro_range = 50;
  EXPECT_EQ(EurocDataset::open(d.root, wide).imu().size(), 41u);
}

TEST(EurocReader, FramesTheImuDoesNotCoverAreWarnedOfWithTheirTimes) {
  // Frames at 1.00, 1.05, 1.10 and 1.15 s; estimator.max_imu_gap_s is 0.05 s.
  // estimator.max_imu_bridge_s is 0.5 s, or 0.08 s where `bridge` says so.
  TinyDataset d("euroc_imu_cover");
  auto warningsFor = [&](const std::function<bool(int)>& keep, double bridge = 0.5) {
    d.rewrite("mav0/imu0/data.csv", tinyImu(keep));
    Config cfg = d.config();
    cfg.estimator.max_imu_bridge_s = bridge;
    return EurocDataset::open(d.root, cfg).warnings();
  };
  EXPECT_TRUE(warningsFor([](int) { return true; }).empty());
  // Ends at 1.05 s: the frame at 1.15 s is 0.1 s past it (1.10 s is within the 0.05 s): it
  // rests on vision, or with a bridge shorter than that it cannot be estimated.
  auto w = warningsFor([](int i) { return i <= 10; });
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("the IMU ends at t=1.050000000, 0.100 s before the last image: 1 frame(s) within "
                      "estimator.max_imu_bridge_s (0.5 s) of it rest on vision alone"),
            std::string::npos)
      << w[0];
  w = warningsFor([](int i) { return i <= 10; }, 0.08);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("the IMU ends at t=1.050000000, 0.100 s before the last image: 1 frame(s) after it cannot be estimated"),
            std::string::npos)
      << w[0];
  // Starts at 1.06 s: the frames at 1.00 and 1.05 s come before it.
  w = warningsFor([](int i) { return i >= 12; });
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("the IMU starts at t=1.060000000, 0.060 s after the first image: 2 frame(s) before it"), std::string::npos)
      << w[0];
  // 1.055 -> 1.145 s missing: a 0.09 s gap, named by where it starts; bridged, or beyond a
  // 0.08 s bridge a reset.
  w = warningsFor([](int i) { return i <= 11 || i >= 29; });
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("1 gap(s) longer than estimator.max_imu_gap_s (0.05 s), which the estimator bridges on vision where "
                      "a camera sees enough landmarks (else it resets): 0.090 s after t=1.055000000"),
            std::string::npos)
      << w[0];
  w = warningsFor([](int i) { return i <= 11 || i >= 29; }, 0.08);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("1 gap(s) longer than estimator.max_imu_bridge_s (0.08 s), where the estimator will reset: 0.090 s "
                      "after t=1.055000000"),
            std::string::npos)
      << w[0];
}

TEST(EurocReader, ACameraOutOfStepWithTheFirstIsWarnedOf) {
  // cam1's stamps 3-15 ms after cam0's, by a different amount each time (free-running cameras):
  // every frame would hold one camera. A constant offset is covered by the pipeline's test.
  TinyDataset d("euroc_out_of_step");
  std::string csv = "#timestamp [ns],filename\n";
  for (int i = 0; i < 4; ++i) {
    const long long t = 1000000000LL + i * 50000000LL + 500000LL;  // the images on disk
    csv += std::to_string(t + 2500000LL + i * 4000000LL) + "," + std::to_string(t) + ".png\n";
  }
  d.rewrite("mav0/cam1/data.csv", csv);
  const EurocDataset ds = EurocDataset::open(d.root, d.config());
  EXPECT_EQ(ds.frames().size(), 8u);
  ASSERT_EQ(ds.warnings().size(), 1u);
  const std::string& w = ds.warnings()[0];
  EXPECT_NE(w.find("camera cam1: only 0 of its 4 images lie within 2.0 ms of a cam0 image"), std::string::npos) << w;
  EXPECT_NE(w.find("spread over 8.0 ms (the cameras are not synchronised)"), std::string::npos) << w;
}
