#include "tracker_common.hpp"

#include "mcvio/core/error.hpp"
#include "mcvio/frontend/engine.hpp"

namespace mcvio {

std::unique_ptr<CameraTracker> makeOpencvTracker(TrackerSetup setup);

std::unique_ptr<CameraTracker> makeCameraTracker(const std::string& backend, TrackerSetup setup) {
  if (!setup.model) throw Error("frontend", "tracker needs a camera model");
  if (!setup.ids) setup.ids = std::make_shared<FeatureIdSource>();
  if (backend == "cpu") return makeEngineTracker(std::move(setup), fe::makeCpuEngine());
  if (backend == "opencv") return makeOpencvTracker(std::move(setup));
  if (backend == "cuda") {
    std::string why;
    if (!fe::cudaEngineAvailable(&why)) throw Error("--frontend cuda", why);
    return makeEngineTracker(std::move(setup), fe::makeCudaEngine());
  }
  throw Error("frontend", "unknown front-end backend '" + backend + "' (cpu, opencv, cuda)");
}

namespace frontend_detail {

std::vector<std::uint8_t> combinedMask(const TrackerSetup& s) {
  const std::size_t n = static_cast<std::size_t>(s.model->width()) * s.model->height();
  if (!s.mask.empty() && s.mask.size() != n)
    throw Error("camera " + std::to_string(s.camera), "mask size does not match the image size");
  std::vector<std::uint8_t> mask;
  if (s.options.use_model_mask) {
    mask = s.model->validMask();
    // A model valid everywhere needs no mask at all.
    if (std::all_of(mask.begin(), mask.end(), [](std::uint8_t v) { return v != 0; })) mask.clear();
  }
  if (!s.mask.empty()) {
    if (mask.empty()) return s.mask;
    for (std::size_t i = 0; i < n; ++i) mask[i] = (mask[i] && s.mask[i]) ? 255 : 0;
  }
  return mask;
}

std::vector<std::uint8_t> erodedMask(std::vector<std::uint8_t> mask, int width, int height, int radius) {
  if (mask.empty() || radius <= 0) return mask;
  // Separable: a pixel survives if its row window, then its column window, is all usable.
  // Running counts of unusable pixels make each pass linear in the image size.
  const auto at = [width](int x, int y) { return static_cast<std::size_t>(y) * width + x; };
  std::vector<std::uint8_t> rows(mask.size());
  for (int y = 0; y < height; ++y) {
    int bad = 0;
    for (int x = 0; x < std::min(radius, width); ++x) bad += mask[at(x, y)] == 0;
    for (int x = 0; x < width; ++x) {
      if (x + radius < width) bad += mask[at(x + radius, y)] == 0;
      if (x - radius - 1 >= 0) bad -= mask[at(x - radius - 1, y)] == 0;
      rows[at(x, y)] = bad == 0 ? 255 : 0;
    }
  }
  for (int x = 0; x < width; ++x) {
    int bad = 0;
    for (int y = 0; y < std::min(radius, height); ++y) bad += rows[at(x, y)] == 0;
    for (int y = 0; y < height; ++y) {
      if (y + radius < height) bad += rows[at(x, y + radius)] == 0;
      if (y - radius - 1 >= 0) bad -= rows[at(x, y - radius - 1)] == 0;
      mask[at(x, y)] = bad == 0 ? 255 : 0;
    }
  }
  return mask;
}

}  // namespace frontend_detail
}  // namespace mcvio
