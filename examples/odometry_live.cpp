// mcvio embedded in a program of its own: sensor data pushed into mcvio::Odometry as a live
// system receives it, poses printed as they come (TUM format: t x y z qx qy qz qw).
//
// The "drivers" here read an EuRoC/ASL folder in time order; a robot's would hand over its
// IMU samples and camera images the same way, from its own callbacks.
//
//   build/examples/odometry_live DATASET [CONFIG] > poses.tum
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <variant>
#include <vector>

#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/pipeline/odometry.hpp"

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: %s DATASET [CONFIG]\n", argv[0]);
    return 2;
  }
  // mcvio logs through spdlog, whose default logger writes to stdout: here the poses go there.
  spdlog::set_default_logger(spdlog::stderr_color_mt("mcvio"));
  try {
    const mcvio::Config config =
        mcvio::configForDataset(argv[1], argc > 2 ? std::optional<std::filesystem::path>(argv[2]) : std::nullopt);
    mcvio::Odometry odo(config);
    std::size_t frames = 0, estimated = 0;
    odo.onFrame([&](const mcvio::EstimatorFrameResult& r) {
      ++frames;
      if (!r.failure.empty())
        std::fprintf(stderr, "reset at t=%s: %s\n", mcvio::formatSeconds(r.t).c_str(), r.failure.c_str());
      if (!r.initialized) return;
      ++estimated;
      const auto& p = r.state.T_world_body.p();
      const auto& q = r.state.T_world_body.q();
      std::printf("%s %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n", mcvio::formatSeconds(r.t).c_str(), p.x(), p.y(), p.z(),
                  q.x(), q.y(), q.z(), q.w());
    });

    // Stand-in drivers: the dataset's IMU samples and images in the order of their stamps.
    // Each call's wall time is kept: the caller's thread pays for the frames it completes.
    const mcvio::EurocDataset ds = mcvio::EurocDataset::open(argv[1], config);
    std::vector<double> frame_calls_ms, imu_calls_ms;
    const auto timed = [&](auto&& call) {
      const std::size_t before = frames;
      const auto t0 = std::chrono::steady_clock::now();
      call();
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      (frames > before ? frame_calls_ms : imu_calls_ms).push_back(ms);
    };
    for (const mcvio::SensorEvent& e : ds.events()) {
      if (const auto* imu = std::get_if<mcvio::ImuSample>(&e)) {
        timed([&] { odo.addImu(*imu); });  // addImu returns the IMU-rate pose, for a controller
        continue;
      }
      std::vector<mcvio::OdometryImage> images;
      for (const auto& im : std::get<mcvio::MultiCameraFrame>(e).images) {
        if (!im) continue;
        // A driver's stamp is the camera's own clock; the dataset's is already on the IMU's.
        const auto& cam = config.cameras[static_cast<std::size_t>(im->camera)];
        images.push_back({im->camera, im->t - mcvio::fromSeconds(cam.time_offset_s), *im->image.get()});
      }
      timed([&] { odo.addImages(std::move(images)); });
    }
    odo.flush();
    std::fprintf(stderr, "%zu frames, %zu estimated\n", frames, estimated);
    const auto quantile = [](std::vector<double> v, double q) {
      if (v.empty()) return 0.0;
      std::sort(v.begin(), v.end());
      return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
    };
    std::fprintf(stderr,
                 "calls that processed a frame: median %.2f ms, p95 %.2f ms (%zu); the others: median %.3f ms, p95 "
                 "%.3f ms (%zu)\n",
                 quantile(frame_calls_ms, 0.5), quantile(frame_calls_ms, 0.95), frame_calls_ms.size(),
                 quantile(imu_calls_ms, 0.5), quantile(imu_calls_ms, 0.95), imu_calls_ms.size());
    return estimated > 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
