#include "tracker_common.hpp"

#include "mcvio/core/error.hpp"
#include "mcvio/frontend/engine.hpp"

namespace mcvio {

std::unique_ptr<CameraTracker> makeEngineTracker(TrackerSetup setup, std::unique_ptr<fe::TrackerEngine> engine);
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

}  // namespace frontend_detail
}  // namespace mcvio
