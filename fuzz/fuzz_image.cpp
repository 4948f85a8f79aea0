// Images as the dataset reader meets them: readImageGray on any bytes (the 8-bit grey PNG
// fast path, then OpenCV's general decoder). A decoded image must hold exactly its pixels.
#include "fuzz_support.hpp"
#include "mcvio/io/image_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = mcvio::fuzz::inputFile(data, size, ".png");
  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    const auto img = mcvio::readImageGray(path);
    if (img.width <= 0 || img.height <= 0 ||
        img.pixels.size() != static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height))
      mcvio::fuzz::finding("decoded image's size does not match its pixels");
  });
  return 0;
}
