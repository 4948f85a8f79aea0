#pragma once
// The image work of a tracker — pyramid, Lucas-Kanade with the forward-backward check,
// Harris corners — behind one interface with a CPU and a CUDA implementation. The tracker
// around it (prediction, masks, RANSAC, spacing, the quad-tree, ids) is shared, so both
// backends make the same decisions from the same numbers. Dependency-free (C++17).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mcvio/core/image.hpp"
#include "mcvio/frontend/harris.hpp"
#include "mcvio/frontend/lk.hpp"

namespace mcvio::fe {

class TrackerEngine {
 public:
  virtual ~TrackerEngine() = default;
  virtual const char* name() const = 0;
  /// The image becomes the current one (pyramid of `levels` levels above the base); the
  /// previous current image becomes the previous one.
  virtual void pushImage(const ImageU8& image, int levels) = 0;
  /// LK from the previous into the current image: `estimates` holds the start positions
  /// and receives the results. With fb_threshold > 0 every tracked point is tracked back
  /// (two finest levels, from the original point) and lost if the round trip is longer.
  virtual void track(const std::vector<Point2f>& points, std::vector<Point2f>& estimates, std::vector<LkStatus>& status,
                     const LkOptions& options, int levels, float fb_threshold) = 0;
  /// Harris corners of the current image at pyramid level `level`, in row-major scan order.
  virtual void detect(int level, const std::uint8_t* mask, const HarrisOptions& options, std::vector<Corner>& out) = 0;
};

std::unique_ptr<TrackerEngine> makeCpuEngine();

/// Whether the CUDA engine can run here; if not, `reason` says why (not built with CUDA, no
/// device, driver too old...).
bool cudaEngineAvailable(std::string* reason);
/// Throws std::runtime_error with the reason when unavailable.
std::unique_ptr<TrackerEngine> makeCudaEngine();

}  // namespace mcvio::fe
