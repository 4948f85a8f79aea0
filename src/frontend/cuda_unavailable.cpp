// Built when the CUDA engine is not: the cuda backend reports why it cannot run.
#include <stdexcept>

#include "mcvio/frontend/engine.hpp"

namespace mcvio::fe {

bool cudaEngineAvailable(std::string* reason) {
  if (reason) *reason = "this build has no CUDA engine (no CUDA compiler found, or MCVIO_WITH_CUDA=OFF)";
  return false;
}

std::unique_ptr<TrackerEngine> makeCudaEngine() {
  std::string why;
  cudaEngineAvailable(&why);
  throw std::runtime_error(why);
}

}  // namespace mcvio::fe
