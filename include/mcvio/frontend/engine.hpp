#pragma once
// The image work of a tracker — pyramid, Lucas-Kanade with the forward-backward check,
// Harris corners — behind one interface with a CPU and a CUDA implementation. The tracker
// around it (prediction, masks, RANSAC, spacing, the quad-tree, ids) is shared, so both
// backends make the same decisions from the same numbers. Dependency-free (C++17).
#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mcvio/core/image.hpp"
#include "mcvio/frontend/anchor_refine.hpp"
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
  /// Whether the anchored refinement or the affine LK will run (they sample the base level's
  /// bytes); without them an engine may keep the base as floats only. Default: they will.
  virtual void setBaseBytesNeeded(bool needed) { (void)needed; }
  /// LK from the previous into the current image: `estimates` holds the start positions
  /// and receives the results. With fb_threshold > 0 every tracked point is tracked back
  /// from the original point and lost if the round trip is longer: on pyramid level
  /// `fb_level` alone (backFinestLevel / backTopLevel), or with fb_level 0 on levels 1 and 0.
  virtual void track(const std::vector<Point2f>& points, std::vector<Point2f>& estimates, std::vector<LkStatus>& status,
                     const LkOptions& options, int levels, float fb_threshold, int fb_level) = 0;
  /// Harris corners of the current image at pyramid level `level`, in row-major scan order.
  virtual void detect(int level, const std::uint8_t* mask, const HarrisOptions& options, std::vector<Corner>& out) = 0;

  // The anchored refinement (anchor_refine.hpp) of the current image's points against each
  // track's first patch. Anchors live in the engine, in numbered slots the caller allocates
  // (0, 1, ...; a slot is overwritten by the next makeAnchors naming it).
  virtual void setAnchorOptions(const AnchorOptions& options) = 0;
  /// The patch around points[k] in the current image becomes slot slots[k]'s anchor; valid[k]
  /// says whether it can be used (inside the image, enough texture).
  virtual void makeAnchors(const std::vector<int>& slots, const std::vector<Point2f>& points, std::vector<std::uint8_t>& valid) = 0;
  /// Refines points[k] (level-0 pixels of the current image, typically the LK results)
  /// against slot slots[k], whose anchor must be valid. Where results[k] is Refined, points[k]
  /// is the refined pixel and spent[k] says whether the anchor must be renewed (its warp has
  /// strayed past max_deformation); any other result leaves points[k] as it was.
  virtual void refineAnchors(const std::vector<int>& slots, std::vector<Point2f>& points, std::vector<AnchorResult>& results,
                             std::vector<std::uint8_t>& spent) = 0;
};

/// The levels the backward pass of the forward-backward check runs on, for a forward pass
/// starting at `top`: from backTopLevel down to backFinestLevel. Backwards the answer is known
/// to within the forward error, so it starts at the original point one level up at most.
inline int backFinestLevel(int top, int fb_level) { return std::clamp(fb_level, 0, std::max(top, 0)); }
inline int backTopLevel(int top, int fb_level) { return std::max(backFinestLevel(top, fb_level), std::min(1, top)); }

std::unique_ptr<TrackerEngine> makeCpuEngine();

/// Whether the CUDA engine can run here; if not, `reason` says why (not built with CUDA, no
/// device, driver too old...).
bool cudaEngineAvailable(std::string* reason);
/// Throws std::runtime_error with the reason when unavailable.
std::unique_ptr<TrackerEngine> makeCudaEngine();

}  // namespace mcvio::fe
