// The text tables a dataset and an evaluation bring: trajectories (TUM, EuRoC/VINS CSV,
// KITTI, the format detected), EuRoC ground truth with its full state, the IMU CSV, PLY
// clouds. The first byte chooses the reader. What is read must be finite where the reader
// promises it, and in time order.
#include <cmath>

#include "fuzz_support.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/io/trajectory_io.hpp"

namespace {

bool finite(const mcvio::Pose& p) {
  return p.p().allFinite() && p.q().coeffs().allFinite() && std::abs(p.q().norm() - 1.0) < 1e-6;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const int which = data[0] % 4;
  static const char* kExtensions[] = {".txt", ".csv", ".csv", ".ply"};
  const auto path = mcvio::fuzz::inputFile(data + 1, size - 1, kExtensions[which], "table");
  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    switch (which) {
      case 0: {
        const auto traj = mcvio::readTrajectory(path);
        for (std::size_t i = 0; i < traj.size(); ++i) {
          if (!finite(traj[i].pose)) mcvio::fuzz::finding("a trajectory pose is not finite or not a unit rotation");
          if (i > 0 && traj[i].t < traj[i - 1].t) mcvio::fuzz::finding("trajectory stamps decrease");
        }
        break;
      }
      case 1: {
        const auto states = mcvio::readEurocGroundTruth(path);
        for (std::size_t i = 0; i < states.size(); ++i) {
          if (!finite(states[i].T_world_body))
            mcvio::fuzz::finding("a ground-truth pose is not finite or not a unit rotation");
          if (i > 0 && states[i].t < states[i - 1].t) mcvio::fuzz::finding("ground-truth stamps decrease");
        }
        if (states.size() >= 2) (void)mcvio::poseAt(states, (states.front().t + states.back().t) / 2);
        break;
      }
      case 2: {
        const auto imu = mcvio::readEurocImu(path);
        for (std::size_t i = 0; i < imu.size(); ++i) {
          if (!imu[i].gyro.allFinite() || !imu[i].accel.allFinite())
            mcvio::fuzz::finding("an IMU sample is not finite");
          if (i > 0 && imu[i].t <= imu[i - 1].t) mcvio::fuzz::finding("IMU stamps do not increase");
        }
        break;
      }
      default: {
        const auto cloud = mcvio::readPly(path);
        for (const auto& p : cloud.points)
          if (!p.allFinite()) mcvio::fuzz::finding("a PLY point is not finite");
        if (!cloud.colors.empty() && cloud.colors.size() != cloud.points.size())
          mcvio::fuzz::finding("PLY colours do not match points");
        if (!cloud.normals.empty() && cloud.normals.size() != cloud.points.size())
          mcvio::fuzz::finding("PLY normals do not match points");
        if (!cloud.times.empty() && cloud.times.size() != cloud.points.size())
          mcvio::fuzz::finding("PLY times do not match points");
        break;
      }
    }
  });
  return 0;
}
