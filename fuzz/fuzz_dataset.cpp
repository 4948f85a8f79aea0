// A whole EuRoC folder as `mcvio run` opens it: two cameras and an IMU, one of whose files
// is the input (the first byte chooses: cam0's data.csv, cam1's, the ground truth, cam0's
// sensor.yaml as `config import` and the reader's default config meet it). The frames and
// the event stream built from an accepted folder must be in time order.
#include <string>

#include "fuzz_support.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"

namespace {

namespace fs = std::filesystem;

const char* kCameraYaml =
    "T_BS:\n  cols: 4\n  rows: 4\n  data: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
    "rate_hz: 20\nresolution: [16, 12]\ncamera_model: pinhole\nintrinsics: [15, 15, 8, 6]\n"
    "distortion_model: radial-tangential\ndistortion_coefficients: [0, 0, 0, 0]\n";

void write(const fs::path& path, const std::string& text) {
  mcvio::fuzz::writeBytes(path, text.data(), text.size());
}

// The fixed part of the folder: IMU from 1.0 to 1.2 s at 200 Hz, two images a camera.
fs::path baseFolder() {
  static const fs::path root = [] {
    const fs::path r = mcvio::fuzz::scratchDir("dataset");
    std::string imu = "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n";
    for (int i = 0; i <= 40; ++i) imu += std::to_string(1000000000LL + i * 5000000LL) + ",0,0,0,0,0,9.81\n";
    write(r / "mav0/imu0/data.csv", imu);
    write(r / "mav0/imu0/sensor.yaml",
          "rate_hz: 200\ngyroscope_noise_density: 1e-4\ngyroscope_random_walk: 1e-5\n"
          "accelerometer_noise_density: 1e-3\naccelerometer_random_walk: 1e-3\n");
    for (int cam = 0; cam < 2; ++cam)
      for (long long t : {1050000000LL, 1100000000LL})
        mcvio::writePng(r / ("mav0/cam" + std::to_string(cam)) / "data" / (std::to_string(t) + ".png"),
                        mcvio::ImageU8(16, 12, 100));
    return r;
  }();
  const std::string csv = "#timestamp [ns],filename\n1050000000,1050000000.png\n1100000000,1100000000.png\n";
  write(root / "mav0/cam0/data.csv", csv);
  write(root / "mav0/cam1/data.csv", csv);
  write(root / "mav0/cam0/sensor.yaml", kCameraYaml);
  write(root / "mav0/cam1/sensor.yaml", kCameraYaml);
  fs::remove_all(root / "mav0/state_groundtruth_estimate0");
  return root;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const fs::path root = baseFolder();
  static const char* kTargets[] = {"mav0/cam0/data.csv", "mav0/cam1/data.csv",
                                   "mav0/state_groundtruth_estimate0/data.csv", "mav0/cam0/sensor.yaml"};
  write(root / kTargets[data[0] % 4], std::string(reinterpret_cast<const char*>(data + 1), size - 1));
  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    const mcvio::Config cfg = mcvio::importEurocDataset(root);
    const auto ds = mcvio::EurocDataset::open(root, cfg);
    for (std::size_t i = 1; i < ds.frames().size(); ++i)
      if (ds.frames()[i].t < ds.frames()[i - 1].t) mcvio::fuzz::finding("frames out of time order");
    mcvio::Timestamp prev = 0;
    bool first = true;
    for (const auto& e : ds.events()) {
      const auto t = mcvio::eventTime(e);
      if (!first && t < prev) mcvio::fuzz::finding("events out of time order");
      prev = t, first = false;
    }
    for (const auto& f : ds.frames())
      for (const auto& img : f.images)
        if (img) (void)mcvio::decodeCalibratedImage(*img, cfg.cameras.at(static_cast<std::size_t>(img->camera)));
  });
  return 0;
}
