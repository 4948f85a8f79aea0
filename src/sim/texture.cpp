#include "mcvio/sim/texture.hpp"

#include <algorithm>
#include <cstring>
#include <cmath>
#include <random>

#include "mcvio/core/error.hpp"

namespace mcvio::sim {

TextureStyle parseTextureStyle(const std::string& name) {
  if (name == "noise") return TextureStyle::Noise;
  if (name == "blobs") return TextureStyle::Blobs;
  if (name == "posters") return TextureStyle::Posters;
  if (name == "mixed") return TextureStyle::Mixed;
  throw Error("texture", "unknown texture style '" + name + "' (noise, blobs, posters, mixed)");
}

Texture::Texture(ImageU8 level0, double texel_m) : size_(level0.width), texel_m_(texel_m), inv_texel_(1.0 / texel_m) {
  if (level0.width != level0.height || level0.width < 2 || (level0.width & (level0.width - 1)) != 0)
    throw Error("texture", "texture must be square with a power-of-two size");
  levels_.push_back(std::move(level0));
  while (levels_.back().width > 1) {
    const ImageU8& src = levels_.back();
    ImageU8 dst(src.width / 2, src.height / 2);
    for (int y = 0; y < dst.height; ++y)
      for (int x = 0; x < dst.width; ++x)
        dst.at(x, y) = static_cast<std::uint8_t>(
            (src.at(2 * x, 2 * y) + src.at(2 * x + 1, 2 * y) + src.at(2 * x, 2 * y + 1) + src.at(2 * x + 1, 2 * y + 1) + 2) / 4);
    levels_.push_back(std::move(dst));
  }
}

float Texture::bilinear(int level, float x, float y) const {
  const ImageU8& img = levels_[static_cast<std::size_t>(level)];
  const int n = img.width, mask = n - 1;
  x -= 0.5f;
  y -= 0.5f;
  const float fx = std::floor(x), fy = std::floor(y);
  const int xi = static_cast<int>(fx), yi = static_cast<int>(fy);
  const int x0 = xi & mask, y0 = yi & mask, x1 = (xi + 1) & mask, y1 = (yi + 1) & mask;
  const float ax = x - fx, ay = y - fy;
  const std::uint8_t* r0 = img.row(y0);
  const std::uint8_t* r1 = img.row(y1);
  const float a = r0[x0], b = r0[x1], c = r1[x0], d = r1[x1];
  return ((a + (b - a) * ax) * (1 - ay) + (c + (d - c) * ax) * ay) * (1.0f / 255.0f);
}

namespace {
// log2 for the mip level: exponent from the float's bits plus a quadratic for the mantissa
// (error < 0.01 level, invisible in the blend between two levels).
float fastLog2(float v) {
  std::uint32_t bits;
  std::memcpy(&bits, &v, 4);
  const float e = static_cast<float>(static_cast<int>((bits >> 23) & 0xff) - 127);
  bits = (bits & 0x007fffffu) | 0x3f800000u;
  float m;
  std::memcpy(&m, &bits, 4);  // mantissa in [1, 2)
  return e + (-0.34484843f * m + 2.02466578f) * m - 0.67487759f;
}
}  // namespace

float Texture::sample(double u_m, double v_m, double footprint_m) const {
  const float texels = static_cast<float>(footprint_m * inv_texel_);
  const float lod = texels > 1.0f ? fastLog2(texels) : 0.0f;
  const int max_level = levels() - 1;
  const float l = std::min(lod, static_cast<float>(max_level));
  const int l0 = static_cast<int>(l);
  const float f = l - static_cast<float>(l0);
  // Wrap in double before going to float, so far-away coordinates keep their precision.
  const double period = static_cast<double>(size_), inv_period = 1.0 / period;
  double x = u_m * inv_texel_, y = v_m * inv_texel_;
  x -= std::floor(x * inv_period) * period;
  y -= std::floor(y * inv_period) * period;
  const float xf = static_cast<float>(x), yf = static_cast<float>(y);
  const float s0 = bilinear(l0, xf / static_cast<float>(1 << l0), yf / static_cast<float>(1 << l0));
  if (f < 1e-3f || l0 >= max_level) return s0;
  const float s1 = bilinear(l0 + 1, xf / static_cast<float>(1 << (l0 + 1)), yf / static_cast<float>(1 << (l0 + 1)));
  return s0 + (s1 - s0) * f;
}

namespace {

// Tileable value noise at lattice period `cells` over an n x n image.
void addValueNoise(std::vector<float>& img, int n, int cells, float amp, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> lattice(static_cast<std::size_t>(cells) * cells);
  for (auto& v : lattice) v = u(rng);
  const float scale = static_cast<float>(cells) / n;
  for (int y = 0; y < n; ++y) {
    const float gy = y * scale;
    const int y0 = static_cast<int>(gy) % cells, y1 = (y0 + 1) % cells;
    float ty = gy - std::floor(gy);
    ty = ty * ty * (3 - 2 * ty);
    for (int x = 0; x < n; ++x) {
      const float gx = x * scale;
      const int x0 = static_cast<int>(gx) % cells, x1 = (x0 + 1) % cells;
      float tx = gx - std::floor(gx);
      tx = tx * tx * (3 - 2 * tx);
      const float a = lattice[y0 * cells + x0], b = lattice[y0 * cells + x1];
      const float c = lattice[y1 * cells + x0], d = lattice[y1 * cells + x1];
      img[static_cast<std::size_t>(y) * n + x] += amp * ((a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty);
    }
  }
}

// Filled ellipses with random grey levels (wrapping across the tile border).
void addBlobs(std::vector<float>& img, int n, int count, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int k = 0; k < count; ++k) {
    const float cx = u(rng) * n, cy = u(rng) * n;
    const float rx = (0.01f + 0.06f * u(rng)) * n, ry = rx * (0.4f + 1.2f * u(rng));
    const float ang = 3.14159f * u(rng), ca = std::cos(ang), sa = std::sin(ang);
    const float level = u(rng) * 1.6f - 0.8f;
    const int r = static_cast<int>(std::max(rx, ry)) + 1;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const float px = dx * ca + dy * sa, py = -dx * sa + dy * ca;
        const float q = px * px / (rx * rx) + py * py / (ry * ry);
        if (q > 1) continue;
        const int x = ((static_cast<int>(cx) + dx) % n + n) % n, y = ((static_cast<int>(cy) + dy) % n + n) % n;
        // Soft edge over the outer 10% so edges are sharp but not aliased.
        const float w = std::min(1.f, (1 - q) * 10.f);
        float& v = img[static_cast<std::size_t>(y) * n + x];
        v = v * (1 - w) + level * w;
      }
  }
}

// Poster-like rectangles: checkerboards, stripes and "text" blocks in high contrast.
void addPosters(std::vector<float>& img, int n, int count, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int k = 0; k < count; ++k) {
    const int w = static_cast<int>((0.08f + 0.18f * u(rng)) * n), h = static_cast<int>((0.08f + 0.2f * u(rng)) * n);
    const int x0 = static_cast<int>(u(rng) * n), y0 = static_cast<int>(u(rng) * n);
    const int kind = static_cast<int>(u(rng) * 3);
    const int cell = 4 + static_cast<int>(u(rng) * 12);
    const float bg = u(rng) < 0.5f ? 0.7f : -0.7f;
    std::vector<float> blocks(64);
    for (auto& b : blocks) b = u(rng) < 0.5f ? 1.f : 0.f;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        float v;
        if (y < 2 || x < 2 || y >= h - 2 || x >= w - 2) {
          v = -bg;  // frame
        } else if (kind == 0) {
          v = ((x / cell + y / cell) % 2) ? 0.8f : -0.8f;
        } else if (kind == 1) {
          v = ((x / cell) % 2) ? 0.7f : -0.6f;
        } else {
          v = blocks[static_cast<std::size_t>(((y / cell) % 8) * 8 + (x / (cell / 2 + 1)) % 8)] > 0 ? -bg : bg;
        }
        img[static_cast<std::size_t>((y0 + y) % n) * n + (x0 + x) % n] = v;
      }
  }
}

}  // namespace

Texture Texture::fromImage(const ImageU8& image, int size, double texel_m) {
  if (image.empty()) throw Error("texture", "empty texture image");
  const int side = std::min(image.width, image.height);
  const int x0 = (image.width - side) / 2, y0 = (image.height - side) / 2;
  // Box pre-filter when shrinking by more than 2x, so the resampling does not alias.
  const int box = std::max(1, side / size / 2);
  ImageU8 out(size, size);
  const double scale = static_cast<double>(side) / size;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double sx = x0 + (x + 0.5) * scale - 0.5, sy = y0 + (y + 0.5) * scale - 0.5;
      double acc = 0;
      int n = 0;
      for (int dy = -box + 1; dy < box; ++dy)
        for (int dx = -box + 1; dx < box; ++dx) {
          const double px = std::clamp(sx + dx, 0.0, image.width - 1.0), py = std::clamp(sy + dy, 0.0, image.height - 1.0);
          const int ix = std::min(static_cast<int>(px), image.width - 2 < 0 ? 0 : image.width - 2);
          const int iy = std::min(static_cast<int>(py), image.height - 2 < 0 ? 0 : image.height - 2);
          const double fx = px - ix, fy = py - iy;
          const int ix1 = std::min(ix + 1, image.width - 1), iy1 = std::min(iy + 1, image.height - 1);
          acc += (1 - fx) * (1 - fy) * image.at(ix, iy) + fx * (1 - fy) * image.at(ix1, iy) + (1 - fx) * fy * image.at(ix, iy1) +
                 fx * fy * image.at(ix1, iy1);
          ++n;
        }
      out.at(x, y) = static_cast<std::uint8_t>(std::lround(acc / n));
    }
  return Texture(std::move(out), texel_m);
}

Texture Texture::procedural(TextureStyle style, std::uint64_t seed, int size, double texel_m) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ULL + 17);
  const int n = size;
  std::vector<float> img(static_cast<std::size_t>(n) * n, 0.f);
  float amp = 0.5f;
  for (int cells = 4; cells <= n / 4 && cells <= 256; cells *= 2, amp *= 0.6f) addValueNoise(img, n, cells, amp, rng);
  switch (style) {
    case TextureStyle::Noise: break;
    case TextureStyle::Blobs: addBlobs(img, n, 80, rng); break;
    case TextureStyle::Posters: addPosters(img, n, 10, rng); break;
    case TextureStyle::Mixed:
      addBlobs(img, n, 40, rng);
      addPosters(img, n, 4, rng);
      break;
  }
  // Fine grain so that close-up views still have texture.
  std::normal_distribution<float> grain(0.f, 0.04f);
  for (auto& v : img) v += grain(rng);
  ImageU8 out(n, n);
  for (std::size_t i = 0; i < img.size(); ++i)
    out.pixels[i] = static_cast<std::uint8_t>(std::clamp(128.f + 110.f * img[i], 0.f, 255.f));
  return Texture(std::move(out), texel_m);
}

}  // namespace mcvio::sim
