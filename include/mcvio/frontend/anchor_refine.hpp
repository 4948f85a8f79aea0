#pragma once
// Drift-free refinement of tracked points against the patch each track started with.
//
// Frame-to-frame LK compares the new image with the previous one, so every step's small
// error stays in the track: over 20-40 frames a twentieth of the simulated euroc-like tracks
// end up more than 5 px from the true projection of the point they started on, although one
// step's error is 0.17 px (median). Here each track keeps its first patch (the anchor) and,
// every frame, the frame-to-frame result is refined against it with an affine warp and a
// gain/offset for the exposure, every sample weighted by Huber so that the few that no longer
// fit (a highlight, foreign texture) neither set the gain nor pull the point: the error no
// longer accumulates, it is bounded by how well an affine warp describes the patch's change
// of view. When the refinement fails or moves the point too far from the frame-to-frame
// result, the track is re-anchored on its current patch.
//
// Dependency-free (raw 8-bit images), so the front-end core keeps building on its own.
#include <cstdint>
#include <vector>

#include "mcvio/frontend/lk.hpp"
#include "mcvio/frontend/vector_width.hpp"

namespace mcvio::fe {

struct AnchorOptions {
  int window = 15;            ///< odd side of the anchored patch [px] (the tracker passes frontend.anchor_window, 21)
  int max_iterations = 8;     ///< Gauss-Newton steps of the affine + photometric warp
  float epsilon = 0.01f;      ///< stop when the translation update is shorter [px]
  float max_shift_px = 1.5f;  ///< largest accepted move from the frame-to-frame result [px]
  float min_ncc = 0.5f;       ///< normalised cross-correlation with the anchor to accept (the tracker passes
                              ///< frontend.anchor_min_ncc: sensor noise alone keeps faint patches below 0.8)
  float min_eigen = 1.0f;      ///< texture an anchor needs: smallest eigenvalue of the translation
                               ///< block per pixel [grey^2/px^2] (LK's threshold)
  float max_deformation = 0.5f;  ///< renew the anchor when |A - I| (sum of entries) exceeds it
  /// Huber threshold in units of the residuals' scale (0 = plain least squares): samples that
  /// no longer fit — a highlight, the far side of an occluding edge — pull the point with a
  /// capped force and are down-weighted in the gain and offset.
  float huber_scale = 2.0f;
  bool simd = true;              ///< vectorised sampling where the CPU has AVX2 (the scalar path is the reference)
};

/// One track's reference patch: zero-mean template and gradients over the window, the
/// Cholesky factor of the 6x6 normal matrix (fixed, inverse compositional), and the current
/// affine deformation from the anchor to the newest image.
struct Anchor {
  std::vector<float> t, gx, gy;  // flat W x W, padded with zeros to whole SIMD lanes
  double L[6][6] = {};
  double sd_sum[6] = {}, sd_t[6] = {};  // sum of the steepest-descent images, and of them times t
  float A[4] = {1, 0, 0, 1};
  float t_norm = 0;  ///< sqrt(sum t^2)
  bool valid = false;
};

enum class AnchorResult : std::uint8_t { Refined = 0, OutOfImage, Singular, Rejected };

/// An 8-bit image without ownership (row stride in bytes).
struct GrayView {
  const std::uint8_t* data = nullptr;
  int width = 0, height = 0, stride = 0;
};

/// Bilinear samples of `img` at t + A (xs[k], ys[k]) for k < count; the offsets lie within
/// `radius` of 0 and every position inside the image. With `allow_simd` and an AVX2 CPU,
/// eight at a time by gathers (the same to float rounding); otherwise the kernels' scalar
/// bilinear sample.
void sampleAffine(const GrayView& img, float tx, float ty, const float A[4], const float* xs, const float* ys,
                  std::size_t count, float radius, float* out, bool allow_simd = true);

/// The same samples for a whole side x side window at offsets (i - side/2, j - side/2), row by
/// row (out[j * side + i]), which xs, ys and count (>= side^2) give flat for the fallback:
/// where the CPU has AVX-512 VBMI (at 16 lanes) and side <= 32, a row's
/// pixels come from four 32-byte row loads and byte permutes instead of gathers, with the same
/// floats as sampleAffine's gathers; on 64-bit ARM (side >= 8) eight samples' pixels come from
/// four 16-byte row loads and NEON table lookups, again with the same floats (the same fused
/// operations); otherwise sampleAffine. Entries from side^2 to count are left unspecified.
void sampleAffineWindow(const GrayView& img, float tx, float ty, const float A[4], int side, const float* xs, const float* ys,
                        std::size_t count, float* out, bool allow_simd = true);
/// How the anchored refinement samples its windows here, in words, for the benchmarks'
/// output: "byte permutes (AVX-512 VBMI)", "AVX2 gathers", "NEON table lookups" or "scalar".
const char* anchorSamplerName();

class AnchorRefiner {
 public:
  explicit AnchorRefiner(const AnchorOptions& o = {});
  const AnchorOptions& options() const { return o_; }

  /// Takes the patch around (x, y) as the anchor; invalid when it leaves the image or has too
  /// little texture for the affine warp.
  void makeAnchor(const GrayView& img, Point2f p, Anchor& a) const;

  /// Refines `q` (the frame-to-frame result, level-0 pixels) against the anchor. On Refined,
  /// `q` and the anchor's warp are updated (and the anchor marked invalid when its warp has
  /// strayed past max_deformation: the caller renews it); otherwise both are left as they were.
  AnchorResult refine(const GrayView& img, Anchor& a, Point2f& q) const;

  /// Vector width of the refinement's sums (vector_width.hpp), as LkTracker::setLanes: 8, or
  /// for 16 the widest the CPU runs; returns the width in use. An anchor made at one width is
  /// refined at the other alike (the same layout, sums equal to float rounding).
  int setLanes(int lanes);
  int lanes() const { return lanes_; }

 private:
  AnchorOptions o_;
  int lanes_ = widestVectorLanes();
  std::vector<float> xs_, ys_;           // window offsets, flat and padded to whole lanes
  std::vector<float> inside_;            // 1 for the window's samples, 0 for the padding
  std::vector<float> rim_xs_, rim_ys_;   // the same for the window with a one-pixel rim
  mutable std::vector<float> samples_;
};

}  // namespace mcvio::fe
