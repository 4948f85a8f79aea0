#pragma once
// Mip-mapped, tileable surface textures in metric units: a texel covers `texel_m` metres and
// sampling takes the footprint of the pixel on the surface, so that distant or grazing
// surfaces are filtered (trilinear) instead of aliasing into flicker.
#include <cstdint>
#include <string>
#include <vector>

#include "mcvio/core/image.hpp"

namespace mcvio::sim {

enum class TextureStyle { Noise, Blobs, Posters, Mixed };

class Texture {
 public:
  /// A size x size (power of two) level-0 image.
  Texture(ImageU8 level0, double texel_m);

  /// Deterministic procedural texture: multi-scale value noise, blobs, edges, poster-like
  /// patterns, depending on the style.
  static Texture procedural(TextureStyle style, std::uint64_t seed, int size, double texel_m);

  /// A texture from a picture: its largest centred square, resampled (bilinear, box-filtered
  /// first when shrinking) to size x size texels.
  static Texture fromImage(const ImageU8& image, int size, double texel_m);

  /// Brightness in [0, 1] at surface coordinates (metres), filtered to `footprint_m`.
  float sample(double u_m, double v_m, double footprint_m) const;

  int size() const { return size_; }
  double texelSize() const { return texel_m_; }
  const ImageU8& level(int i) const { return levels_[static_cast<std::size_t>(i)]; }
  int levels() const { return static_cast<int>(levels_.size()); }

 private:
  float bilinear(int level, float x, float y) const;
  std::vector<ImageU8> levels_;
  int size_;
  double texel_m_, inv_texel_;
};

TextureStyle parseTextureStyle(const std::string& name);

}  // namespace mcvio::sim
