#pragma once
// Pyramidal Lucas-Kanade tracking of sparse points (inverse-compositional: the template's
// gradients and normal matrix are computed once per level, each iteration only resamples the
// new image). Coordinates are level-0 pixels; level L is the image downsampled 2^L times.
#include <cstdint>
#include <vector>

#include "mcvio/frontend/image_pyramid.hpp"
#include "mcvio/frontend/vector_width.hpp"

namespace mcvio::fe {

struct Point2f {
  float x = 0, y = 0;
};

/// The largest LK window the trackers take (the config's bound; the CUDA engine's shared memory).
constexpr int kMaxLkWindow = 31;

struct LkOptions {
  int window = 21;           ///< odd window side [px], the same at every level
  int max_iterations = 30;   ///< per level
  float epsilon = 0.01f;     ///< stop when an update is shorter [px at that level]
  /// The same above level 0: a coarse level need only bring the point into the next level's
  /// reach, which then refines it. 0.04 cut the euroc-like CPU time 7 % at unchanged track
  /// error and drift (docs/benchmarks.md).
  float coarse_epsilon = 0.04f;
  float min_eigen = 1.0f;    ///< smallest eigenvalue of the gradient tensor per pixel at level 0
                             ///< [grey^2/px^2], /4 per level; 1.0 chosen on the simulated
                             ///< euroc-like sequence (2.0 lost 40% more tracks, 0.5 tracked worse)
  float max_residual = 40.f; ///< mean absolute intensity error above which a track is lost [grey]
  /// Iterations of an affine refinement of the window at level 0 after the translational
  /// solution (0 = off). It removes the bias that rotation and scale of the patch put in a
  /// translation-only estimate (a few tenths of a pixel at 1-2 degrees of in-plane rotation).
  int affine_iterations = 0;
};

enum class LkStatus : std::uint8_t { Tracked = 0, LowTexture, LeftImage, Diverged };

class LkTracker {
 public:
  /// Tracks `points` of `prev` into `next`. `estimates` holds the initial guesses (level-0
  /// coordinates; typically the points themselves or a gyro prediction) and receives the
  /// results. `top_level` <= min(prev.levels(), next.levels()) - 1 is where tracking starts,
  /// `finest_level` (<= top_level) where it stops: above 0 the result is that level's, scaled
  /// to level-0 pixels (a check that needs no more precision than that level's).
  void track(const ImagePyramid& prev, const ImagePyramid& next, const std::vector<Point2f>& points,
             std::vector<Point2f>& estimates, std::vector<LkStatus>& status, const LkOptions& options, int top_level,
             std::vector<float>* residual = nullptr, int finest_level = 0);

  /// Affine refinement at one level: refines `q` and the 2x2 patch deformation `A` (row-major,
  /// start from identity). Returns false if the normal equations are singular.
  bool refineAffine(const PaddedImage& prev, const PaddedImage& next, Point2f p, Point2f& q, float A[4], const LkOptions& o);

  /// One point at one level (exposed for tests and the CUDA reference): refines `q` (level
  /// coordinates) for the template around `p` (level coordinates). Returns the status.
  LkStatus trackLevel(const PaddedImage& prev, const PaddedImage& next, Point2f p, Point2f& q, const LkOptions& o,
                      float* residual, int level = 0);

  /// Vector width of the window loops (vector_width.hpp): 8 lanes, or for 16 the widest the
  /// CPU has; returns the width now used. The widths' results differ by float rounding only
  /// (the sums are added in another order).
  int setLanes(int lanes);
  int lanes() const { return lanes_; }

 private:
  int lanes_ = widestVectorLanes();
  std::vector<float> tmpl_;                     // affine refinement: template with a one-pixel rim
  std::vector<float> rim_, tv_, gx_, gy_, wv_;  // trackLevel: rim samples; template, gradients,
                                                // weights in rows padded to lanes_
  std::vector<double> sd_;
};

}  // namespace mcvio::fe
