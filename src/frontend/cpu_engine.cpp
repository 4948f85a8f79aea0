#include "mcvio/frontend/engine.hpp"

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "mcvio/frontend/image_pyramid.hpp"

namespace mcvio::fe {

namespace {

class CpuEngine final : public TrackerEngine {
 public:
  const char* name() const override { return "cpu"; }

  void pushImage(const ImageU8& image, int levels) override {
    std::swap(prev_, curr_);
    curr_.build(image, levels, base_bytes_);
  }

  // Without the bytes the base level's copy is a third cheaper (floats straight from the
  // image rows) and 0.4 MB less goes through the cache each frame.
  void setBaseBytesNeeded(bool needed) override { base_bytes_ = needed; }

  void track(const std::vector<Point2f>& points, std::vector<Point2f>& estimates, std::vector<LkStatus>& status,
             const LkOptions& o, int levels, float fb_threshold, int fb_level) override {
    lk_.track(prev_, curr_, points, estimates, status, o, levels);
    if (fb_threshold <= 0) return;
    back_ = points;
    lk_.track(curr_, prev_, estimates, back_, back_status_, o, backTopLevel(levels, fb_level), nullptr,
              backFinestLevel(levels, fb_level));
    const float thr2 = fb_threshold * fb_threshold;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const float dx = back_[i].x - points[i].x, dy = back_[i].y - points[i].y;
      if (status[i] == LkStatus::Tracked && (back_status_[i] != LkStatus::Tracked || dx * dx + dy * dy > thr2))
        status[i] = LkStatus::Diverged;
    }
  }

  void detect(int level, const std::uint8_t* mask, const HarrisOptions& o, std::vector<Corner>& out) override {
    harris_.detect(curr_.level(level), mask, o, out);
  }

  void setAnchorOptions(const AnchorOptions& o) override { refiner_ = AnchorRefiner(o); }

  void makeAnchors(const std::vector<int>& slots, const std::vector<Point2f>& points, std::vector<std::uint8_t>& valid) override {
    const GrayView img = current();
    valid.assign(slots.size(), 0);
    for (std::size_t k = 0; k < slots.size(); ++k) {
      const auto slot = static_cast<std::size_t>(slots[k]);
      if (slot >= anchors_.size()) anchors_.resize(slot + 1);
      refiner_.makeAnchor(img, points[k], anchors_[slot]);
      valid[k] = anchors_[slot].valid;
    }
  }

  void refineAnchors(const std::vector<int>& slots, std::vector<Point2f>& points, std::vector<AnchorResult>& results,
                     std::vector<std::uint8_t>& spent) override {
    const GrayView img = current();
    results.assign(slots.size(), AnchorResult::Singular);
    spent.assign(slots.size(), 0);
    for (std::size_t k = 0; k < slots.size(); ++k) {
      const auto slot = static_cast<std::size_t>(slots[k]);
      if (slot >= anchors_.size()) continue;
      Anchor& a = anchors_[slot];
      Point2f q = points[k];
      results[k] = refiner_.refine(img, a, q);
      if (results[k] == AnchorResult::Refined) points[k] = q, spent[k] = !a.valid;
    }
  }

 private:
  // The base level of the current pyramid: the same pixels as the image pushed.
  GrayView current() const {
    const PaddedImage& l = curr_.level(0);
    if (l.buffer.empty()) throw std::logic_error("cpu engine: anchors used after setBaseBytesNeeded(false)");
    return {l.origin(), l.width, l.height, l.stride};
  }

  bool base_bytes_ = true;
  ImagePyramid prev_, curr_;
  LkTracker lk_;
  AnchorRefiner refiner_;
  std::vector<Anchor> anchors_;  // by slot
  HarrisDetector harris_;
  std::vector<Point2f> back_;
  std::vector<LkStatus> back_status_;
};

}  // namespace

std::unique_ptr<TrackerEngine> makeCpuEngine() { return std::make_unique<CpuEngine>(); }

}  // namespace mcvio::fe
