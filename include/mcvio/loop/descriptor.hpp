#pragma once
// Binary descriptors for recognising a place again: BRIEF-like comparisons of box-smoothed
// intensities, the pattern turned so that its "down" is where gravity points in the image.
// A visual-inertial system knows gravity in every frame, so two views of a corner taken with
// the camera rolled differently get the same descriptor without the cost (or the ambiguity)
// of an orientation from the image itself.
#include <array>
#include <bit>
#include <cstdint>
#include <optional>

#include "mcvio/core/geometry.hpp"
#include "mcvio/core/image.hpp"

namespace mcvio {

struct Descriptor {
  std::array<std::uint64_t, 4> bits{};
};

inline int hamming(const Descriptor& a, const Descriptor& b) {
  int d = 0;
  for (std::size_t i = 0; i < a.bits.size(); ++i) d += std::popcount(a.bits[i] ^ b.bits[i]);
  return d;
}

/// The pattern's reach from the feature's pixel (a disc of this radius, plus the 5 x 5 box):
/// features nearer than this to the border get no descriptor.
constexpr int kDescriptorRadiusPx = 15;

/// 256 comparisons of 5 x 5 box means at point pairs drawn once (a fixed seed) in a disc of
/// radius 12 px around `pixel`, the pattern's y axis along `down` (a unit vector in the image:
/// the direction gravity goes from the feature). nullopt where the pattern leaves the image
/// or `down` is not a unit vector (gravity along the camera's axis: pass (0, 1) there).
std::optional<Descriptor> describe(const ImageU8& image, const Vec2& pixel, const Vec2& down);

}  // namespace mcvio
