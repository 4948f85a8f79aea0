// The CUDA engine's own source (../cuda_engine.cu) compiled as C++ against the CPU emulator,
// under other names for its two entry points so that it links beside the real engine or the
// "not built with CUDA" stub. Tests only: it runs the kernels thread by thread.
#define cudaEngineAvailable emulatedCudaEngineAvailable
#define makeCudaEngine makeEmulatedCudaEngine
#include "../cuda_engine.cu"
