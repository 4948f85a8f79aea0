#include "mcvio/loop/descriptor.hpp"

#include <cmath>
#include <vector>

namespace mcvio {
namespace {

struct PointPair {
  float ax, ay, bx, by;
};

// Pairs drawn uniformly in the disc from a fixed 64-bit LCG, so every build and run has the
// same pattern (std:: distributions differ between standard libraries).
std::vector<PointPair> makePattern() {
  constexpr double kRadius = 12.0;
  std::uint64_t state = 0x9e3779b97f4a7c15ULL;
  auto uniform = [&state] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) * (1.0 / 9007199254740992.0) * 2.0 - 1.0;  // [-1, 1)
  };
  auto inDisc = [&](float& x, float& y) {
    double u, v;
    do {
      u = uniform();
      v = uniform();
    } while (u * u + v * v > 1.0);
    x = static_cast<float>(u * kRadius);
    y = static_cast<float>(v * kRadius);
  };
  std::vector<PointPair> pairs(256);
  for (auto& p : pairs) {
    do {
      inDisc(p.ax, p.ay);
      inDisc(p.bx, p.by);
    } while (std::hypot(p.ax - p.bx, p.ay - p.by) < 2.0f);  // pairs closer than a box compare noise
  }
  return pairs;
}

const std::vector<PointPair>& pattern() {
  static const std::vector<PointPair> p = makePattern();
  return p;
}

}  // namespace

std::optional<Descriptor> describe(const ImageU8& image, const Vec2& pixel, const Vec2& down) {
  if (!std::isfinite(pixel.x()) || !std::isfinite(pixel.y()) || std::abs(down.norm() - 1.0) > 1e-3) return std::nullopt;
  const int cx = static_cast<int>(std::lround(pixel.x()));
  const int cy = static_cast<int>(std::lround(pixel.y()));
  constexpr int R = kDescriptorRadiusPx;
  if (cx - R < 0 || cy - R < 0 || cx + R >= image.width || cy + R >= image.height) return std::nullopt;

  // The patch's integral image: a box mean is then four reads.
  constexpr int N = 2 * R + 1;
  std::array<std::int32_t, (N + 1) * (N + 1)> integral{};
  for (int y = 0; y < N; ++y) {
    const std::uint8_t* row = image.row(cy - R + y) + (cx - R);
    std::int32_t run = 0;
    for (int x = 0; x < N; ++x) {
      run += row[x];
      integral[(y + 1) * (N + 1) + x + 1] = integral[y * (N + 1) + x + 1] + run;
    }
  }
  // Box sum of the 5 x 5 pixels around patch offset (dx, dy) from the centre.
  auto box = [&](int dx, int dy) {
    const int x0 = R + dx - 2, y0 = R + dy - 2;  // inside [0, N - 5] for |d| <= R - 3
    return integral[(y0 + 5) * (N + 1) + x0 + 5] - integral[y0 * (N + 1) + x0 + 5] - integral[(y0 + 5) * (N + 1) + x0] +
           integral[y0 * (N + 1) + x0];
  };
  // The pattern's axes in the image: y along gravity, x to its right.
  const double ux = down.y(), uy = -down.x();
  const double vx = down.x(), vy = down.y();
  auto turned = [&](float px, float py, int& dx, int& dy) {
    dx = static_cast<int>(std::lround(px * ux + py * vx));
    dy = static_cast<int>(std::lround(px * uy + py * vy));
  };
  Descriptor d;
  const auto& pairs = pattern();
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    int ax, ay, bx, by;
    turned(pairs[i].ax, pairs[i].ay, ax, ay);
    turned(pairs[i].bx, pairs[i].by, bx, by);
    if (box(ax, ay) < box(bx, by)) d.bits[i / 64] |= std::uint64_t{1} << (i % 64);
  }
  return d;
}

}  // namespace mcvio
