// The `opencv` backend: VINS-Mono's feature tracker rebuilt on OpenCV calls with its
// defaults (goodFeaturesToTrack with max 150 / quality 0.01 / min distance 30, pyramidal LK
// 21x21 with 3 levels, fundamental-matrix RANSAC with a 1 px threshold on points undistorted
// to a virtual 460 px pinhole, the circle mask that keeps the longest tracks). It is the
// reference every speed claim of the `cpu` and `cuda` backends is measured against.
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <numeric>

#include "mcvio/core/error.hpp"
#include "tracker_common.hpp"

namespace mcvio {

namespace {

class OpencvTracker final : public CameraTracker {
 public:
  explicit OpencvTracker(TrackerSetup s) : setup_(std::move(s)) {
    // One core per camera, like the other backends: OpenCV's own thread pool would otherwise
    // spread goodFeaturesToTrack over cores the other cameras and the back-end use, and its
    // workers' spin-waiting lands in the calling thread's CPU time (5x on a 2-core VM).
    cv::setNumThreads(1);
    const auto m = frontend_detail::combinedMask(setup_);
    const int w = setup_.model->width(), h = setup_.model->height();
    base_mask_ = m.empty() ? cv::Mat(h, w, CV_8UC1, cv::Scalar(255)) : cv::Mat(h, w, CV_8UC1, const_cast<std::uint8_t*>(m.data())).clone();
  }
  std::string_view backend() const override { return "opencv"; }

  CameraFeatures track(const ImageU8& image, Timestamp t, const std::optional<Mat3>&, bool) override {
    const frontend_detail::TrackTimer timer;
    const auto& o = setup_.options;
    const CameraModel& cam = *setup_.model;
    if (image.width != cam.width() || image.height != cam.height())
      throw Error("camera " + std::to_string(setup_.camera), "image size does not match the calibration");
    cv::Mat cur(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.pixels.data()));
    CameraFeatures out;
    out.camera = setup_.camera;
    out.t = t;
    const double dt = have_prev_ ? toSeconds(t - prev_t_) : 0.0;
    std::vector<Feature> next;
    if (have_prev_ && !features_.empty()) {
      std::vector<cv::Point2f> p0, p1;
      for (const auto& f : features_) p0.emplace_back(static_cast<float>(f.pixel.x()), static_cast<float>(f.pixel.y()));
      std::vector<uchar> status;
      std::vector<float> err;
      cv::calcOpticalFlowPyrLK(prev_, cur, p0, p1, status, err, cv::Size(21, 21), 3);  // VINS-Mono
      std::vector<Feature> tracked;
      std::vector<cv::Point2f> u0, u1;
      // VINS: undistorted points on a virtual pinhole of focal 460 px centred in the image.
      auto virtualPinhole = [&](const Vec3& b) {
        return cv::Point2f(static_cast<float>(460.0 * b.x() / b.z() + cam.width() / 2.0),
                           static_cast<float>(460.0 * b.y() / b.z() + cam.height() / 2.0));
      };
      for (std::size_t i = 0; i < features_.size(); ++i) {
        const Vec2 px(p1[i].x, p1[i].y);
        if (!status[i] || !cam.inImage(px, 1.0)) continue;
        const auto b = cam.unproject(px);
        if (!b || b->z() <= 1e-3 || features_[i].bearing.z() <= 1e-3) continue;  // the F test needs a pinhole view
        u0.push_back(virtualPinhole(features_[i].bearing));
        u1.push_back(virtualPinhole(*b));
        tracked.push_back(frontend_detail::advanced(features_[i], px, *b, dt));
      }
      if (u0.size() >= 8) {
        std::vector<uchar> inl;
        cv::findFundamentalMat(u0, u1, cv::FM_RANSAC, o.ransac_threshold_px, 0.99, inl);
        for (std::size_t i = 0; i < tracked.size(); ++i)
          if (inl[i]) next.push_back(tracked[i]);
      } else {
        next = tracked;
      }
    }
    // setMask: longest tracks first, each blocks a disc of min distance for the others.
    std::stable_sort(next.begin(), next.end(), [](const Feature& a, const Feature& b) { return a.track_length > b.track_length; });
    cv::Mat mask = base_mask_.clone();
    features_.clear();
    for (const auto& f : next) {
      const cv::Point pt(static_cast<int>(std::lround(f.pixel.x())), static_cast<int>(std::lround(f.pixel.y())));
      if (mask.at<uchar>(pt) == 255) {
        features_.push_back(f);
        cv::circle(mask, pt, o.min_distance_px, 0, -1);
      }
    }
    const int wanted = o.max_features - static_cast<int>(features_.size());
    if (wanted > 0) {
      std::vector<cv::Point2f> corners;
      // VINS-Mono: Shi-Tomasi corners, quality level 0.01 of the strongest.
      cv::goodFeaturesToTrack(cur, corners, wanted, 0.01, o.min_distance_px, mask);
      for (const auto& c : corners) frontend_detail::addNewFeature(features_, out, *setup_.ids, cam, Vec2(c.x, c.y));
    }
    cur.copyTo(prev_);
    have_prev_ = true;
    prev_t_ = t;
    out.features = features_;
    timer.stamp(out);
    return out;
  }

 private:
  TrackerSetup setup_;
  cv::Mat base_mask_, prev_;
  bool have_prev_ = false;
  Timestamp prev_t_ = 0;
  std::vector<Feature> features_;
};

}  // namespace

std::unique_ptr<CameraTracker> makeOpencvTracker(TrackerSetup setup) { return std::make_unique<OpencvTracker>(std::move(setup)); }

}  // namespace mcvio
