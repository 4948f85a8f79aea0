#pragma once
// Renders a camera's view of a Scene by casting the ray of every pixel through the camera
// model (so fisheye views beyond 180 degrees are right), sampling textures filtered to the
// pixel's footprint, then adding vignetting, exposure gain, motion blur and sensor noise.
#include <cstdint>
#include <vector>

#include "mcvio/camera/camera_model.hpp"
#include "mcvio/core/image.hpp"
#include "mcvio/sim/scene.hpp"

namespace mcvio::sim {

struct RenderOptions {
  double noise_std = 2.0;          ///< Gaussian sensor noise [grey levels]
  double vignetting = 0.25;        ///< brightness loss at 90 degrees off-axis (cos^4-like falloff)
  double exposure_variation = 0.1; ///< relative amplitude of slow exposure (gain) changes
  int motion_blur_samples = 1;     ///< poses averaged over the exposure; 1 = no blur
  double exposure_time_s = 0.005;
  float sky = 0.9f;                ///< brightness where a ray hits nothing
};

class CameraRenderer {
 public:
  explicit CameraRenderer(const CameraModel& camera);

  /// One image (and range image, 1 mm units along the ray, 0 = no surface or outside the
  /// model) seen from the camera poses `T_world_cam` (several for motion blur; the first is
  /// the one the range image is taken from). `gain` scales brightness (exposure).
  void render(const Scene& scene, const std::vector<Pose>& T_world_cam, double gain, const RenderOptions& options,
              std::uint64_t noise_seed, ImageU8& image, std::vector<std::uint16_t>* range_mm) const;

  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  std::vector<Vec3> bearing_;      // per pixel, camera frame; zero where the model has no ray
  std::vector<float> pixel_angle_; // angular size of a pixel [rad]
  std::vector<float> vignette_;    // 1 - cos^4(off-axis angle), scaled by RenderOptions::vignetting
};

}  // namespace mcvio::sim
