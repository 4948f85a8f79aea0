#pragma once
// Front-end options (the `frontend:` block of the config). Plain data, no dependencies, so
// the front-end core can include it. The budget and spacing are VINS-Mono's; the tracking
// and detection defaults of the cpu backend were chosen by measurement on the simulated
// euroc-like sequence (docs/benchmarks.md). The opencv baseline keeps VINS-Mono's own
// settings (21x21 window, 3 levels, Shi-Tomasi quality 0.01) whatever is set here.
#include <string>

namespace mcvio {

struct FrontendOptions {
  std::string backend = "cpu";      ///< cpu | opencv | cuda | auto | groundtruth
  std::string profile = "accurate"; ///< accurate | fast: what the other keys default to (applyFrontendProfile)
  int max_features = 150;           ///< feature budget per camera
  int min_distance_px = 30;         ///< between a new corner and any existing track
  int pyramid_levels = 3;           ///< LK pyramid levels above the base image
  int lk_window = 15;               ///< LK window side in pixels (odd)
  int lk_affine_iterations = 0;     ///< affine refinement at the finest level (0 = off)
  int lk_max_iterations = 30;
  bool anchor_refinement = true;    ///< refine every track against its first patch (affine, gain):
                                    ///< halved the euroc-like ATE (docs/benchmarks.md); ~+0.8 ms per
                                    ///< frame with the 21-px patch and 150 tracks
  int anchor_window = 21;           ///< side of the anchored patch [px] (odd); 21 against 15: step error
                                    ///< p95 -15 %, drift p95 -25 % on euroc-like (docs/benchmarks.md)
  double anchor_max_shift_px = 1.5; ///< re-anchor when the refinement moves a point farther
  double anchor_huber_scale = 2.0;  ///< Huber weights in the anchored refinement (and its gain), threshold in
                                    ///< units of the residuals' scale (0 = least squares); docs/frontend.md
  double anchor_min_ncc = 0.5;      ///< a refinement whose NCC with the anchor is lower is refused and the track
                                    ///< re-anchored; 0.5, not 0.8: sensor noise alone keeps low-contrast patches
                                    ///< below 0.8, and those refinements drift less (docs/benchmarks.md)
  double lk_epsilon_px = 0.01;      ///< LK stops when an update is shorter than this
  double fb_threshold_px = 1.0;     ///< forward-backward check; <= 0 disables it
  int fb_level = 0;                 ///< pyramid level the backward pass runs on alone (cpu / cuda; 0: levels 1 and
                                    ///< 0). 1 costs less and drops more steps: fewer outliers, but the helmet's
                                    ///< back-end lost accuracy with the tracks (docs/benchmarks.md, session 15)
  double ransac_threshold_px = 1.0; ///< essential-matrix RANSAC, on bearings at focal length
  int harris_block_size = 3;        ///< structure-tensor window
  double harris_k = 0.04;
  double harris_quality = 2e-5;     ///< response threshold relative to the strongest corner (Harris grows with
                                    ///< contrast^4); 2e-5 fills the 150-feature budget (1e-4: ~110)
  int nms_radius_px = 2;            ///< non-maximum suppression radius
  int detection_level = 1;          ///< pyramid level Harris runs on (1 = half resolution, 4x cheaper)
  bool gyro_prediction = true;      ///< start LK from the IMU-rotated position
  bool use_model_mask = true;       ///< mask the model's invalid region (fisheye border)
  int detection_margin_px = 30;     ///< new corners keep this far from masked pixels (cpu / cuda): tracks
                                    ///< born nearer a 190-degree lens's image circle lagged their points
                                    ///< (docs/benchmarks.md); tracks themselves end when their patch
                                    ///< would reach the mask
  double groundtruth_noise_px = 0.5; ///< groundtruth backend: pixel noise added to the true projections
  double groundtruth_noise_correlation = 0.0; ///< groundtruth backend: frame-to-frame correlation of a
                                              ///< track's noise, in [0, 1) (0 = white)
};

/// The profiles of the cpu and cuda trackers, as starting values the config's own keys
/// override. `accurate` (the default): the values above, every track refined against its
/// anchor so that its error does not accumulate. `fast`: no anchored refinement and the
/// backward check on pyramid level 1 alone: about half the CPU time (about a fifth of the
/// opencv baseline's on euroc-like, 0.18-0.20 with the machine's phase) with frame-to-frame
/// errors as small, but a track's drift grows with its age and the back-end's error with it
/// (docs/frontend.md, docs/benchmarks.md).
/// Returns false, changing nothing, for an unknown name.
inline bool applyFrontendProfile(FrontendOptions& o, const std::string& profile) {
  if (profile != "accurate" && profile != "fast") return false;
  o.profile = profile;
  const FrontendOptions defaults;
  o.anchor_refinement = profile == "fast" ? false : defaults.anchor_refinement;
  o.fb_level = profile == "fast" ? 1 : defaults.fb_level;
  return true;
}

}  // namespace mcvio
