// The `cpu` tracker (around the CPU engine, or the CUDA engine's kernels run by the CPU
// emulator), or the `opencv` baseline, on images no dataset should hold but a camera can send:
// the input describes a short sequence of 160 x 120 frames — a textured base image moved by
// sub-pixel shifts, with damage laid over it (constant rectangles, a black or a saturated
// frame, stripes, the input's own bytes pasted in) — and the choice of backend, profile,
// camera model (pinhole, or a 190-degree fisheye with its image circle) and gyro rotation
// (none, right, or wrong). Whatever the pixels, every output feature must be finite, inside
// the image, with a unit bearing, ids unique, the budget kept, and a track's length one more
// than the frame before.
#include <cmath>
#include <map>
#include <set>

#include "emulated_engine.hpp"
#include "fuzz_support.hpp"
#include "mcvio/frontend/tracker.hpp"
#include "mcvio/io/config.hpp"  // CameraConfig::makeModel

namespace {

constexpr int kW = 160, kH = 120;

struct Bytes {
  const std::uint8_t* p;
  std::size_t n, at = 0;
  std::uint8_t next() { return at < n ? p[at++] : 0; }
  bool done() const { return at >= n; }
};

float texture(double x, double y, unsigned seed) {
  // A smooth multi-scale pattern with corners everywhere (sums of rotated sines).
  double v = 0;
  for (int k = 0; k < 4; ++k) {
    const double a = 0.7 * k + 0.3 * seed, f = 0.08 * (k + 1);
    v += std::sin(f * (x * std::cos(a) + y * std::sin(a)) + seed) *
         std::sin(f * 1.3 * (y * std::cos(a) - x * std::sin(a)));
  }
  return static_cast<float>(128 + 30 * v);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 4) return 0;
  Bytes in{data, size};
  const std::uint8_t mode = in.next();
  const bool fast = mode & 1, fisheye = mode & 2;
  // The gyro rotation: 0 none, 1 the identity (right for pure shifts only), 2 a wrong 10-degree turn.
  const int gyro = (mode >> 2) % 3;
  const bool opencv = mode & 32;             // the VINS-Mono baseline, which a user can pick as well
  const bool cuda = !opencv && (mode & 64);  // the CUDA engine's kernels, run by the CPU emulator
  const unsigned seed = in.next();
  const int frames = 2 + in.next() % 5;

  static const mcvio::CameraModelPtr models[2] = {
      [] {
        mcvio::CameraConfig c;
        c.model = mcvio::CameraModelType::PinholeRadtan;
        c.intrinsics = {120, 120, 80, 60}, c.distortion = {0, 0, 0, 0}, c.width = kW, c.height = kH;
        return c.makeModel();
      }(),
      [] {
        mcvio::CameraConfig c;
        c.model = mcvio::CameraModelType::KannalaBrandt;
        c.intrinsics = {45, 45, 80, 60}, c.distortion = {0, 0, 0, 0}, c.width = kW, c.height = kH, c.fov_deg = 190;
        return c.makeModel();
      }()};
  mcvio::TrackerSetup setup;
  setup.model = models[fisheye ? 1 : 0];
  mcvio::applyFrontendProfile(setup.options, fast ? "fast" : "accurate");
  setup.options.min_distance_px = 10;
  setup.options.detection_margin_px = 8;
  setup.ids = std::make_shared<mcvio::FeatureIdSource>();
  const int max_features = setup.options.max_features;

  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    auto tracker = cuda ? mcvio::makeEngineTracker(setup, mcvio::fe::makeEmulatedCudaEngine())
                        : mcvio::makeCameraTracker(opencv ? "opencv" : "cpu", setup);
    std::map<std::uint64_t, int> last_length;
    double sx = 0, sy = 0;
    for (int f = 0; f < frames; ++f) {
      sx += (static_cast<int>(in.next()) - 128) / 32.0;  // up to 4 px a frame
      sy += (static_cast<int>(in.next()) - 128) / 32.0;
      mcvio::ImageU8 img(kW, kH);
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x)
          img.at(x, y) = static_cast<std::uint8_t>(std::clamp(texture(x + sx, y + sy, seed), 0.f, 255.f));
      // Damage, until the frame's op list ends (0) or the input does.
      for (int op = in.next(); op != 0 && !in.done(); op = in.next()) {
        const int x0 = in.next() % kW, y0 = in.next() % kH, w = 1 + in.next() % kW, h = 1 + in.next() % kH,
                  v = in.next();
        switch (op % 5) {
          case 0:  // a constant rectangle
            for (int y = y0; y < std::min(kH, y0 + h); ++y)
              for (int x = x0; x < std::min(kW, x0 + w); ++x) img.at(x, y) = static_cast<std::uint8_t>(v);
            break;
          case 1:  // the whole frame one value (black, saturated, anything)
            std::fill(img.pixels.begin(), img.pixels.end(), static_cast<std::uint8_t>(v));
            break;
          case 2:  // stripes: an edge with no corner along it
            for (int y = 0; y < kH; ++y)
              for (int x = x0; x < std::min(kW, x0 + w); ++x) img.at(x, y) = ((x / (1 + v % 8)) & 1) ? 255 : 0;
            break;
          case 3:  // the input's own bytes pasted in
            for (int y = y0; y < std::min(kH, y0 + h) && !in.done(); ++y)
              for (int x = x0; x < std::min(kW, x0 + w) && !in.done(); ++x) img.at(x, y) = in.next();
            break;
          default:  // contrast scaled by v / 64
            for (auto& p : img.pixels) p = static_cast<std::uint8_t>(std::clamp((p - 128) * v / 64 + 128, 0, 255));
        }
      }
      std::optional<mcvio::Mat3> R;
      if (gyro == 1 && f > 0) R = mcvio::Mat3::Identity();
      if (gyro == 2 && f > 0) R = Eigen::AngleAxisd(0.17, mcvio::Vec3::UnitY()).toRotationMatrix();
      const auto out = tracker->track(img, 1'000'000'000LL + f * 50'000'000LL, R, gyro == 1);
      if (static_cast<int>(out.features.size()) > max_features) mcvio::fuzz::finding("more features than the budget");
      std::set<std::uint64_t> ids;
      std::map<std::uint64_t, int> length;
      for (const auto& ft : out.features) {
        if (!ft.pixel.allFinite() || !ft.bearing.allFinite() || !ft.velocity.allFinite())
          mcvio::fuzz::finding("a feature is not finite");
        if (ft.pixel.x() < 0 || ft.pixel.y() < 0 || ft.pixel.x() > kW - 1 || ft.pixel.y() > kH - 1)
          mcvio::fuzz::finding("a feature outside the image");
        if (std::abs(ft.bearing.norm() - 1.0) > 1e-6) mcvio::fuzz::finding("a bearing is not a unit vector");
        if (!ids.insert(ft.id).second) mcvio::fuzz::finding("two features with one id");
        const auto it = last_length.find(ft.id);
        if (it != last_length.end() ? ft.track_length != it->second + 1 : ft.track_length != 1)
          mcvio::fuzz::finding("a track's length did not step by one");
        length[ft.id] = ft.track_length;
      }
      last_length = std::move(length);
    }
  });
  return 0;
}
