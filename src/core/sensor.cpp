#include "mcvio/core/sensor.hpp"

#include "mcvio/core/error.hpp"

namespace mcvio {

LazyImage LazyImage::fromImage(ImageU8 image, std::string source) {
  auto shared = std::make_shared<const ImageU8>(std::move(image));
  LazyImage lazy(std::move(source), [shared] { return *shared; });
  lazy.state_->image = shared;
  return lazy;
}

ImageU8Ptr LazyImage::get() const {
  if (!state_) throw Error("", "image requested from an empty LazyImage");
  std::lock_guard lock(state_->mutex);
  if (!state_->image) state_->image = std::make_shared<const ImageU8>(state_->loader());
  return state_->image;
}

const std::string& LazyImage::source() const {
  static const std::string empty;
  return state_ ? state_->source : empty;
}

void LazyImage::release() const {
  if (!state_) return;
  std::lock_guard lock(state_->mutex);
  state_->image.reset();
}

}  // namespace mcvio
