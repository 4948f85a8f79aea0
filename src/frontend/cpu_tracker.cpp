// mcvio's own tracker (the `cpu` and `cuda` backends): the image work runs on a
// TrackerEngine (CPU or CUDA), the decisions here — prediction, masks, RANSAC on bearings,
// spacing, the quad-tree, ids — are the same for both.
#include <algorithm>
#include <cmath>
#include <ctime>

#include "mcvio/core/error.hpp"
#include "mcvio/frontend/anchor_refine.hpp"
#include "mcvio/frontend/engine.hpp"
#include "mcvio/frontend/quadtree.hpp"
#include "mcvio/frontend/ransac.hpp"
#include "mcvio/frontend/tracker.hpp"
#include "tracker_common.hpp"

namespace mcvio {

double threadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double wallMs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

namespace {

class EngineTracker final : public CameraTracker {
 public:
  EngineTracker(TrackerSetup setup, std::unique_ptr<fe::TrackerEngine> engine)
      : setup_(std::move(setup)), engine_(std::move(engine)),
        backend_(engine_->name()),
        grid_(setup_.options.min_distance_px, setup_.model->width(), setup_.model->height()) {
    const auto& o = setup_.options;
    // Masked pixels (the black ring around a fisheye's image circle, the rig's body) do not
    // move with the scene: a patch that holds them lags behind its point. Tracks end before
    // their patch reaches the mask; new corners keep a wider margin (detection_margin_px).
    const int w = setup_.model->width(), h = setup_.model->height();
    std::vector<std::uint8_t> mask = frontend_detail::combinedMask(setup_);
    const std::vector<std::uint8_t> detection_area = frontend_detail::erodedMask(mask, w, h, o.detection_margin_px);
    area_ = frontend_detail::UsableArea(frontend_detail::erodedMask(std::move(mask), w, h, patchRadius(o)), w, h);
    engine_->setAnchorOptions(anchorOptions(o));
    engine_->setBaseBytesNeeded(o.anchor_refinement || o.lk_affine_iterations > 0);
    lk_.window = o.lk_window;
    lk_.max_iterations = o.lk_max_iterations;
    lk_.epsilon = static_cast<float>(o.lk_epsilon_px);
    lk_.coarse_epsilon = std::max(lk_.coarse_epsilon, lk_.epsilon);
    lk_.affine_iterations = o.lk_affine_iterations;
    harris_.block_size = o.harris_block_size;
    harris_.k = static_cast<float>(o.harris_k);
    harris_.quality = static_cast<float>(o.harris_quality);
    harris_.nms_radius = o.nms_radius_px;
    // Detection may run on a pyramid level above the base: the mask is decimated to match.
    const int L = o.detection_level;
    int det_w = w, det_h = h;
    for (int l = 0; l < L; ++l) det_w = (det_w + 1) / 2, det_h = (det_h + 1) / 2;
    det_mask_.assign(static_cast<std::size_t>(det_w) * det_h, 255);
    if (!detection_area.empty()) {
      const int s = 1 << L;
      for (int y = 0; y < det_h; ++y)
        for (int x = 0; x < det_w; ++x) {
          // Usable only if every base pixel it covers is usable.
          bool ok = true;
          for (int dy = 0; dy < s && ok; ++dy)
            for (int dx = 0; dx < s && ok; ++dx) {
              const int bx = std::min(w - 1, x * s + dx), by = std::min(h - 1, y * s + dy);
              ok = detection_area[static_cast<std::size_t>(by) * w + bx] != 0;
            }
          det_mask_[static_cast<std::size_t>(y) * det_w + x] = ok ? 255 : 0;
        }
    }
    harris_.border = std::max(4, o.lk_window / 2 >> L);
  }

  std::string_view backend() const override { return backend_; }

  CameraFeatures track(const ImageU8& image, Timestamp t, const std::optional<Mat3>& R_prev_curr,
                       bool rotation_accurate) override {
    const frontend_detail::TrackTimer timer;
    const auto& o = setup_.options;
    const CameraModel& cam = *setup_.model;
    if (image.width != cam.width() || image.height != cam.height())
      throw Error("camera " + std::to_string(setup_.camera),
                  "image is " + std::to_string(image.width) + "x" + std::to_string(image.height) + ", calibration says " +
                      std::to_string(cam.width()) + "x" + std::to_string(cam.height()));
    engine_ms_ = 0;
    inEngine([&] { engine_->pushImage(image, o.pyramid_levels); });
    CameraFeatures out;
    out.camera = setup_.camera;
    out.t = t;
    const double dt = have_prev_ ? toSeconds(t - prev_t_) : 0.0;
    bool grid_holds_tracks = false;  // set by the thinning, so that detection need not add them again

    if (have_prev_ && !features_.empty()) {
      tracked_from_.swap(features_);  // the previous frame's tracks; features_ gets the survivors
      trackAndVerify(cam, R_prev_curr, rotation_accurate, dt, t);
      // A gyro rotation that is wrong (a glitch within the gyro's range, a wrong extrinsic
      // rotation) starts LK far off and lets RANSAC judge against it: the frame loses nearly
      // every track (one 30 rad/s sample: 1 of 105 kept). When more than half are lost the step
      // is taken again from the old pixels without the rotation and the pass that kept more
      // wins. Not reached on the simulated sequences (their figures are unchanged to the digit);
      // a frame that reaches it costs a second LK pass.
      const bool rotation_used = R_prev_curr && (o.gyro_prediction || rotation_accurate);
      if (rotation_used && tracked_from_.size() >= 20 && 2 * features_.size() < tracked_from_.size()) {
        with_rotation_.swap(features_);
        trackAndVerify(cam, std::nullopt, false, dt, t);
        if (features_.size() < with_rotation_.size()) features_.swap(with_rotation_);
      }

      // Longest tracks first; drop tracks crowding a longer one (VINS' min-distance rule).
      if (o.min_distance_px > 0) {
        frontend_detail::thinByDistance(features_, grid_, order_, kept_);
        grid_holds_tracks = true;  // the grid holds exactly the tracks kept
      }
    } else if (!have_prev_) {
      features_.clear();
    }

    // 4. Top up with Harris corners spread by the quad-tree. When the last detection could
    // not fill the budget (the view has no more corners 30 px apart), detect again only
    // once tracks were lost or a few frames passed: it would find the same corners. A camera
    // with nothing to track detects at every frame: the first image after a black-out or a
    // lens cap must give corners at once, or the estimator's blind spell runs on (a 3 s
    // black-out then reset it at the second frame back).
    const int wanted = o.max_features - static_cast<int>(features_.size());
    const bool stale = features_.empty() || frames_since_detection_ >= 4 ||
                       static_cast<int>(features_.size()) + 2 < after_detection_;
    if (wanted > 0 && (!detection_exhausted_ || stale)) {
      frames_since_detection_ = 0;
      const int L = o.detection_level;
      inEngine([&] { engine_->detect(L, det_mask_.data(), harris_, corners_); });
      const float s = static_cast<float>(1 << L);
      // Corners far enough from existing tracks and from each other (strongest first, as
      // goodFeaturesToTrack does), then the quad-tree spreads the ones to keep. Those near a
      // track go first, whatever their order, so only the rest are sorted.
      if (!grid_holds_tracks) {
        grid_.clear();
        for (const auto& f : features_) grid_.add(f.pixel);
      }
      candidates_.clear();
      for (const auto& c : corners_) {
        const fe::Corner base{c.x * s, c.y * s, c.score};  // level-L pixel x sits on base pixel 2^L x
        if (!grid_.near(Vec2(base.x, base.y))) candidates_.push_back(base);
      }
      std::sort(candidates_.begin(), candidates_.end(), [](const fe::Corner& a, const fe::Corner& b) {
        return a.score != b.score ? a.score > b.score : a.y != b.y ? a.y < b.y : a.x < b.x;
      });
      std::size_t n = 0;
      for (const auto& c : candidates_) {
        const Vec2 px(c.x, c.y);
        if (grid_.near(px)) continue;
        grid_.add(px);
        candidates_[n++] = c;
      }
      candidates_.resize(n);
      selected_.clear();
      for (std::size_t i : fe::quadTreeSelect(candidates_, static_cast<std::size_t>(wanted), cam.width(), cam.height()))
        selected_.push_back(candidates_[i]);
      if (L > 0)
        fe::refineCorners(image.pixels.data(), image.width, image.height, image.width, 1 << L, harris_, selected_.data(),
                          selected_.size());
      for (const auto& c : selected_) frontend_detail::addNewFeature(features_, out, *setup_.ids, cam, Vec2(c.x, c.y));
      after_detection_ = static_cast<int>(features_.size());
      detection_exhausted_ = after_detection_ < o.max_features;
    } else {
      ++frames_since_detection_;
    }
    if (o.anchor_refinement) updateAnchors();
    have_prev_ = true;
    prev_t_ = t;
    out.features = features_;
    out.engine_wall_ms = engine_ms_;
    timer.stamp(out);
    return out;
  }

 private:
  // One engine call, its wall time added to engine_ms_: the benchmark tells the image work
  // from the decisions made here, which the cuda backend also makes on the host. Wall time,
  // not thread-CPU time: that clock is a system call on these VMs (1.4 us a reading, ten
  // readings a frame), and the decisions never wait, so outside the engine wall is CPU.
  template <class Call>
  void inEngine(Call&& call) {
    const double t0 = wallMs();
    call();
    engine_ms_ += wallMs() - t0;
  }

  // The farthest a tracked patch reaches from its centre at the base level: LK's window or
  // the anchor's, and the pixel beyond that bilinear samples and gradients read.
  static int patchRadius(const FrontendOptions& o) {
    return std::max(o.lk_window, o.anchor_refinement ? o.anchor_window : 0) / 2 + 2;
  }

  static fe::AnchorOptions anchorOptions(const FrontendOptions& o) {
    fe::AnchorOptions a;
    a.window = o.anchor_window;
    a.max_shift_px = static_cast<float>(o.anchor_max_shift_px);
    a.huber_scale = static_cast<float>(o.anchor_huber_scale);
    a.min_ncc = static_cast<float>(o.anchor_min_ncc);
    return a;
  }

  // Slot of a feature's anchor (in the engine), or -1.
  int anchorSlot(std::uint64_t id) const { return slot_of_.find(id); }

  // Steps 1-3 from tracked_from_ (the previous frame's tracks) into features_: predict with
  // the rotation where there is one, LK forward and back, the anchored refinement, the mask,
  // bearings and RANSAC (with the rotation as its prior where it is accurate).
  void trackAndVerify(const CameraModel& cam, const std::optional<Mat3>& R_prev_curr, bool rotation_accurate, double dt,
                    Timestamp t) {
    const auto& o = setup_.options;
    // 1. Predict (gyro rotation), track forward, then back for the forward-backward check.
    pts_.clear();
    est_.clear();
    for (const auto& f : tracked_from_) {
      pts_.push_back({static_cast<float>(f.pixel.x()), static_cast<float>(f.pixel.y())});
      Vec2 guess = f.pixel;
      if (R_prev_curr && o.gyro_prediction)
        if (auto p = cam.project(R_prev_curr->transpose() * f.bearing); p && cam.inImage(*p)) guess = *p;
      est_.push_back({static_cast<float>(guess.x()), static_cast<float>(guess.y())});
    }
    inEngine([&] {
      engine_->track(pts_, est_, status_, lk_, o.pyramid_levels, static_cast<float>(o.fb_threshold_px), o.fb_level);
    });
    // 1b. Against each track's first patch, so that the steps' errors do not accumulate.
    refined_ = est_;
    if (o.anchor_refinement) refineAgainstAnchors();
    // 2. Keep tracks inside the image and the mask; bearings; 3. RANSAC on bearings. RANSAC
    // judges the frame-to-frame step (previous pixel -> LK result), the track keeps its
    // anchored pixel: that pixel may also remove drift accumulated earlier, which is no
    // epipolar motion. Judging the anchored pixels dropped the tracks so corrected (simulated
    // corridor: init rate 97 -> 87 % over 60 starts); judging both and keeping the step's
    // pixel where only it passed kept more drift (p95 2.3 -> 2.7 px) and gained nothing.
    kept_.clear();
    prev_b_.clear();
    curr_b_.clear();
    for (std::size_t i = 0; i < tracked_from_.size(); ++i) {
      if (status_[i] != fe::LkStatus::Tracked) continue;
      const Vec2 px(refined_[i].x, refined_[i].y), step(est_[i].x, est_[i].y);
      if (!area_.contains(cam, px)) continue;
      const auto b = cam.unproject(px);
      const auto b_step = o.anchor_refinement ? cam.unproject(step) : b;  // without anchors, the same pixel
      if (!b || !b_step) continue;
      prev_b_.push_back(tracked_from_[i].bearing);
      curr_b_.push_back(*b_step);
      kept_.push_back(frontend_detail::advanced(tracked_from_[i], px, *b, dt));
    }
    RansacOptions ro;
    ro.threshold_rad = o.ransac_threshold_px / cam.focalLength();
    ro.seed = static_cast<std::uint64_t>(t);
    const auto inliers = ransacBearings(prev_b_, curr_b_, rotation_accurate ? R_prev_curr : std::nullopt, ro);
    features_.clear();
    for (std::size_t i = 0; i < kept_.size(); ++i)
      if (inliers[i]) features_.push_back(kept_[i]);
  }

  void refineAgainstAnchors() {
    slots_.clear();
    points_.clear();
    which_.clear();
    for (std::size_t i = 0; i < tracked_from_.size(); ++i) {
      if (status_[i] != fe::LkStatus::Tracked) continue;
      const int slot = anchorSlot(tracked_from_[i].id);
      if (slot < 0 || !anchor_valid_[static_cast<std::size_t>(slot)]) continue;
      slots_.push_back(slot);
      points_.push_back(est_[i]);
      which_.push_back(i);
    }
    inEngine([&] { engine_->refineAnchors(slots_, points_, results_, spent_); });
    for (std::size_t k = 0; k < slots_.size(); ++k) {
      const bool refined = results_[k] == fe::AnchorResult::Refined;
      if (refined) refined_[which_[k]] = points_[k];
      // A failed refinement re-anchors the track on its current patch once the frame is
      // done; so does a spent anchor (warp too far from the identity).
      if (!refined || spent_[k]) anchor_valid_[static_cast<std::size_t>(slots_[k])] = 0;
    }
  }

  // Anchors for the features as they leave this frame: kept where valid, taken from the
  // current image for new tracks and for those whose refinement failed; the rest freed.
  void updateAnchors() {
    next_anchors_.clear();
    slots_.clear();
    points_.clear();
    for (const auto& f : features_) {
      int slot = anchorSlot(f.id);
      if (slot < 0) {
        if (free_.empty()) {
          free_.push_back(static_cast<int>(anchor_valid_.size()));
          anchor_valid_.push_back(0);
        }
        slot = free_.back();
        free_.pop_back();
        anchor_valid_[static_cast<std::size_t>(slot)] = 0;
      }
      if (!anchor_valid_[static_cast<std::size_t>(slot)]) {
        slots_.push_back(slot);
        points_.push_back({static_cast<float>(f.pixel.x()), static_cast<float>(f.pixel.y())});
      }
      next_anchors_.emplace_back(f.id, slot);
    }
    inEngine([&] { engine_->makeAnchors(slots_, points_, made_); });
    for (std::size_t k = 0; k < slots_.size(); ++k) anchor_valid_[static_cast<std::size_t>(slots_[k])] = made_[k];
    // The slots of tracks that ended go back to the free list: a slot still in use is one a
    // kept track holds (new tracks take only slots freed in earlier frames).
    in_use_.assign(anchor_valid_.size(), 0);
    for (const auto& a : next_anchors_) in_use_[static_cast<std::size_t>(a.second)] = 1;
    for (const auto& a : anchors_)
      if (!in_use_[static_cast<std::size_t>(a.second)]) free_.push_back(a.second);
    anchors_.swap(next_anchors_);
    slot_of_.rebuild(anchors_);
  }

  TrackerSetup setup_;
  frontend_detail::UsableArea area_;  // where tracks may go: the mask eroded by a patch's reach
  std::vector<std::uint8_t> det_mask_;
  std::unique_ptr<fe::TrackerEngine> engine_;
  std::string backend_;
  double engine_ms_ = 0;
  fe::LkOptions lk_;
  fe::HarrisOptions harris_;
  std::vector<std::uint8_t> anchor_valid_;  // by slot: whether the engine's anchor there is usable
  std::vector<int> free_;
  std::vector<std::pair<std::uint64_t, int>> anchors_, next_anchors_;  // (feature id, slot) of the anchors
  std::vector<std::uint8_t> in_use_;
  frontend_detail::IdTable slot_of_;  // anchors_ by id, for the two lookups a track makes each frame
  bool have_prev_ = false;
  Timestamp prev_t_ = 0;
  bool detection_exhausted_ = false;
  int frames_since_detection_ = 0, after_detection_ = 0;
  std::vector<Feature> features_, kept_;
  std::vector<Feature> tracked_from_, with_rotation_;  // the previous frame's tracks; the first pass's survivors
  frontend_detail::DistanceGrid grid_;  // minimum-distance tests, reused every frame
  std::vector<std::uint32_t> order_;
  // Scratch reused every frame (no allocation in the steady state).
  std::vector<fe::Point2f> pts_, est_, refined_;
  std::vector<fe::LkStatus> status_;
  std::vector<Vec3> prev_b_, curr_b_;
  std::vector<fe::Corner> corners_, candidates_, selected_;
  std::vector<int> slots_;
  std::vector<fe::Point2f> points_;
  std::vector<std::size_t> which_;
  std::vector<fe::AnchorResult> results_;
  std::vector<std::uint8_t> spent_, made_;
};

}  // namespace

std::unique_ptr<CameraTracker> makeEngineTracker(TrackerSetup setup, std::unique_ptr<fe::TrackerEngine> engine) {
  return std::make_unique<EngineTracker>(std::move(setup), std::move(engine));
}

}  // namespace mcvio
