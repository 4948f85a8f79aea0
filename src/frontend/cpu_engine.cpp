#include "mcvio/frontend/engine.hpp"

#include <algorithm>
#include <utility>

#include "mcvio/frontend/image_pyramid.hpp"

namespace mcvio::fe {

namespace {

class CpuEngine final : public TrackerEngine {
 public:
  const char* name() const override { return "cpu"; }

  void pushImage(const ImageU8& image, int levels) override {
    std::swap(prev_, curr_);
    curr_.build(image, levels);
  }

  void track(const std::vector<Point2f>& points, std::vector<Point2f>& estimates, std::vector<LkStatus>& status,
             const LkOptions& o, int levels, float fb_threshold) override {
    lk_.track(prev_, curr_, points, estimates, status, o, levels);
    if (fb_threshold <= 0) return;
    // Backwards the answer is known to within the forward error: start at the original
    // point and use only the two finest levels.
    back_ = points;
    lk_.track(curr_, prev_, estimates, back_, back_status_, o, std::min(1, levels));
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

 private:
  ImagePyramid prev_, curr_;
  LkTracker lk_;
  HarrisDetector harris_;
  std::vector<Point2f> back_;
  std::vector<LkStatus> back_status_;
};

}  // namespace

std::unique_ptr<TrackerEngine> makeCpuEngine() { return std::make_unique<CpuEngine>(); }

}  // namespace mcvio::fe
