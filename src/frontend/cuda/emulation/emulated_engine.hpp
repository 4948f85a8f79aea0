#pragma once
// The CUDA engine run by the CPU emulator (emulator.hpp): the same kernels and host code as
// the GPU's, for tests where no GPU exists.
#include <memory>
#include <string>

#include "emulator.hpp"
#include "mcvio/frontend/engine.hpp"

namespace mcvio::fe {
/// Always true (the emulator is the device); `reason` is left as it was.
bool emulatedCudaEngineAvailable(std::string* reason);
std::unique_ptr<TrackerEngine> makeEmulatedCudaEngine();
}  // namespace mcvio::fe
