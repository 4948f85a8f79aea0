// The CPU emulator of CUDA that runs the engine's kernels in CI (src/frontend/cuda/emulation):
// its warps' shuffles and barriers give what a GPU gives, and what a GPU would punish —
// a lane leaving while others wait for it, a deadlock, a host pointer handed to a kernel,
// a launch too large, a copy past an allocation — is reported, not forgiven.
#include <cstdint>
#include <numeric>
#include <vector>

#include "cuda_runtime.h"
#include "mini_test.hpp"

namespace {

// Each warp sums its lanes' ids by an xor butterfly; every lane ends with the same sum.
__global__ void warpSumKernel(const int* in, int* out, int width) {
  const int t = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
  int v = in[t];
  for (int o = width / 2; o > 0; o >>= 1) v += __shfl_xor_sync(0xffffffffu, v, o, width);
  out[t] = v;
}

// Threads exchange values through shared memory across warps, with or without the barrier.
__global__ void reverseKernel(int* out, int n, bool barrier) {
  MCVIO_DYNAMIC_SHARED(int, s);
  const int t = static_cast<int>(threadIdx.x);
  s[t] = t;
  if (barrier) __syncthreads();
  out[t] = s[n - 1 - t];
}

__global__ void leavesEarlyKernel(int* out) {
  const int lane = static_cast<int>(threadIdx.x % 32);
  if (lane == 3) return;
  out[lane] = __shfl_xor_sync(0xffffffffu, lane, 1);
}

__global__ void deadlockKernel(int* out) {
  const int lane = static_cast<int>(threadIdx.x % 32);
  if (lane < 16)
    __syncwarp();  // waits for lanes 16-31 ...
  else
    __syncthreads();  // ... which wait for lanes 0-15
  out[lane] = lane;
}

__global__ void writeKernel(int* out) {
  out[threadIdx.x] = static_cast<int>(threadIdx.x);
}

int* deviceInts(std::size_t n) {
  int* p = nullptr;
  CHECK(cudaMalloc(&p, n * sizeof(int)) == cudaSuccess);
  return p;
}

}  // namespace

TEST_CASE("emulator: warp shuffles sum each warp and each width-wide group, in either lane order") {
  const int n = 128;  // two blocks of two warps
  std::vector<int> host(n);
  std::iota(host.begin(), host.end(), 0);
  int* in = deviceInts(n);
  int* out = deviceInts(n);
  CHECK(cudaMemcpyAsync(in, host.data(), n * sizeof(int), cudaMemcpyHostToDevice) == cudaSuccess);
  for (auto order : {cuemu::LaneOrder::Forward, cuemu::LaneOrder::Reverse})
    for (int width : {32, 8}) {
      cuemu::setLaneOrder(order);
      MCVIO_LAUNCH(warpSumKernel, 2, n / 2, 0, nullptr)(in, out, width);
      CHECK(cudaGetLastError() == cudaSuccess);
      std::vector<int> got(n);
      CHECK(cudaMemcpyAsync(got.data(), out, n * sizeof(int), cudaMemcpyDeviceToHost) == cudaSuccess);
      for (int t = 0; t < n; ++t) {
        const int first = t / width * width;  // the group's sum: width ids from `first`
        CHECK_MSG(got[static_cast<std::size_t>(t)] == width * first + width * (width - 1) / 2,
                  "thread " << t << " width " << width);
      }
    }
  cuemu::setLaneOrder(cuemu::LaneOrder::Forward);
  cudaFree(in);
  cudaFree(out);
}

TEST_CASE(
    "emulator: __syncthreads orders shared memory across warps; without it a thread reads what is not yet written") {
  const int n = 128;
  int* out = deviceInts(n);
  std::vector<int> got(n);
  MCVIO_LAUNCH(reverseKernel, 1, n, n * sizeof(int), nullptr)(out, n, true);
  CHECK(cudaMemcpyAsync(got.data(), out, n * sizeof(int), cudaMemcpyDeviceToHost) == cudaSuccess);
  for (int t = 0; t < n; ++t) CHECK(got[static_cast<std::size_t>(t)] == n - 1 - t);
  // Thread 0 runs to its end before thread 127 starts: it reads shared memory's poison.
  MCVIO_LAUNCH(reverseKernel, 1, n, n * sizeof(int), nullptr)(out, n, false);
  CHECK(cudaMemcpyAsync(got.data(), out, n * sizeof(int), cudaMemcpyDeviceToHost) == cudaSuccess);
  CHECK_MSG(got[0] == -1, "thread 0 read " << got[0]);
  cudaFree(out);
}

TEST_CASE("emulator: a lane that returns while the others shuffle with it, and a deadlock, are errors") {
  int* out = deviceInts(32);
  CHECK_THROWS_WITH(MCVIO_LAUNCH(leavesEarlyKernel, 1, 32, 0, nullptr)(out), "for lane 3, which has returned");
  CHECK_THROWS_WITH(MCVIO_LAUNCH(deadlockKernel, 1, 64, 0, nullptr)(out), "deadlock");
  // The emulator is usable again after an error.
  MCVIO_LAUNCH(writeKernel, 1, 32, 0, nullptr)(out);
  std::vector<int> got(32);
  CHECK(cudaMemcpyAsync(got.data(), out, 32 * sizeof(int), cudaMemcpyDeviceToHost) == cudaSuccess);
  CHECK(got[31] == 31);
  cudaFree(out);
}

TEST_CASE("emulator: a host pointer given to a kernel is refused, naming the kernel and argument") {
  std::vector<int> host(32);
  CHECK_THROWS_WITH(MCVIO_LAUNCH(writeKernel, 1, 32, 0, nullptr)(host.data()), "kernel writeKernel, argument 1");
  int* pinned = nullptr;
  CHECK(cudaMallocHost(&pinned, 32 * sizeof(int)) == cudaSuccess);
  CHECK_THROWS_WITH(MCVIO_LAUNCH(writeKernel, 1, 32, 0, nullptr)(pinned), "is pinned host memory");
  cudaFreeHost(pinned);
}

TEST_CASE("emulator: launches a GPU refuses report an invalid configuration at the next cudaGetLastError") {
  int* out = deviceInts(2048);
  MCVIO_LAUNCH(writeKernel, 1, 2048, 0, nullptr)(out);  // more than 1024 threads per block
  CHECK(cudaGetLastError() == cudaErrorInvalidConfiguration);
  CHECK(cudaGetLastError() == cudaSuccess);                   // not sticky, as on a GPU
  MCVIO_LAUNCH(writeKernel, 1, 32, 64 * 1024, nullptr)(out);  // past the default 48 KiB of shared memory
  CHECK(cudaGetLastError() == cudaErrorInvalidConfiguration);
  MCVIO_LAUNCH(writeKernel, 0, 32, 0, nullptr)(out);  // an empty grid
  CHECK(cudaGetLastError() == cudaErrorInvalidConfiguration);
  cudaFree(out);
}

TEST_CASE("emulator: allocations start poisoned, copies are checked against them and counted") {
  cuemu::resetStats();
  int* d = deviceInts(25);
  std::vector<int> host(26, 7);
  CHECK(cudaMemcpyAsync(host.data(), d, 25 * sizeof(int), cudaMemcpyDeviceToHost) == cudaSuccess);
  CHECK(host[0] == -1 && host[24] == -1 && host[25] == 7);  // 0xFF bytes
  CHECK_THROWS_WITH(cudaMemcpyAsync(d, host.data(), 26 * sizeof(int), cudaMemcpyHostToDevice),
                    "not inside one device allocation");
  CHECK_THROWS_WITH(cudaMemcpyAsync(d, d + 1, 4, cudaMemcpyDeviceToHost), "is device memory");  // the kind says host
  CHECK_THROWS_WITH(cudaMemsetAsync(d + 1, 0, 25 * sizeof(int)), "not inside one device allocation");
  int* pinned = nullptr;
  CHECK(cudaMallocHost(&pinned, 25 * sizeof(int)) == cudaSuccess);
  CHECK(cudaMemcpyAsync(d, pinned, 25 * sizeof(int), cudaMemcpyHostToDevice) == cudaSuccess);
  const cuemu::Stats s = cuemu::stats();
  CHECK(s.bytes_to_host == 25 * sizeof(int));
  CHECK(s.bytes_to_device == 25 * sizeof(int));
  CHECK(s.pageable_async_copies == 1);  // the copy into the std::vector
  CHECK(s.device_bytes_allocated >= 25 * sizeof(int));
  CHECK_THROWS_WITH(cudaFree(host.data()), "which cudaMalloc did not return");
  cudaFreeHost(pinned);
  cudaFree(d);
  cudaStream_t stream = nullptr;
  CHECK(cudaStreamCreateWithFlags(&stream, cudaStreamNonBlocking) == cudaSuccess);
  CHECK(cudaStreamSynchronize(stream) == cudaSuccess);
  CHECK(cudaStreamDestroy(stream) == cudaSuccess);
  CHECK(cudaStreamSynchronize(stream) == cudaErrorInvalidResourceHandle);  // destroyed
}

TEST_CASE("emulator: device flags are refused once the device is active, and the refusal is the last error until read") {
  int* d = deviceInts(1);  // the context exists now (it may have before)
  CHECK(cudaSetDeviceFlags(cudaDeviceScheduleBlockingSync) == cudaErrorSetOnActiveProcess);
  CHECK(cudaGetLastError() == cudaErrorSetOnActiveProcess);
  CHECK(cudaGetLastError() == cudaSuccess);
  cudaFree(d);
}

__global__ void addOneKernel(const int* in, int* out) { out[threadIdx.x] = in[threadIdx.x] + 1; }

TEST_CASE("emulator: a captured graph replays its copy and launch with the data of the moment; a wait invalidates a capture") {
  int *pinned = nullptr, *in = deviceInts(32), *out = deviceInts(32);
  CHECK(cudaMallocHost(&pinned, 32 * sizeof(int)) == cudaSuccess);
  cudaStream_t s = nullptr;
  CHECK(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking) == cudaSuccess);
  CHECK(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal) == cudaSuccess);
  CHECK(cudaMemcpyAsync(in, pinned, 32 * sizeof(int), cudaMemcpyHostToDevice, s) == cudaSuccess);
  MCVIO_LAUNCH(addOneKernel, 1, 32, 0, s)(in, out);
  cudaGraph_t graph = nullptr;
  CHECK(cudaStreamEndCapture(s, &graph) == cudaSuccess && graph);
  cudaGraphExec_t exec = nullptr;
  CHECK(cudaGraphInstantiate(&exec, graph, 0) == cudaSuccess);
  CHECK(cudaGraphDestroy(graph) == cudaSuccess);  // the executable graph lives on
  cuemu::resetStats();
  for (int round : {10, 20}) {
    for (int k = 0; k < 32; ++k) pinned[k] = round + k;  // the graph copies what is there at launch
    CHECK(cudaGraphLaunch(exec, s) == cudaSuccess);
    std::vector<int> got(32);
    CHECK(cudaMemcpyAsync(got.data(), out, 32 * sizeof(int), cudaMemcpyDeviceToHost, s) == cudaSuccess);
    CHECK_MSG(got[0] == round + 1 && got[31] == round + 32, "round " << round << ": " << got[0] << " " << got[31]);
  }
  const cuemu::Stats st = cuemu::stats();
  CHECK(st.graph_launches == 2 && st.graph_nodes == 4 && st.launches == 0);
  CHECK(cudaGraphExecDestroy(exec) == cudaSuccess);
  // A wait inside a capture: refused, and the capture is invalidated.
  CHECK(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal) == cudaSuccess);
  CHECK(cudaStreamSynchronize(s) == cudaErrorStreamCaptureUnsupported);
  CHECK(cudaStreamEndCapture(s, &graph) == cudaErrorStreamCaptureInvalidated && !graph);
  // So is an allocation, and a copy from pageable memory cannot be captured at all.
  CHECK(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal) == cudaSuccess);
  int* more = nullptr;
  CHECK(cudaMalloc(&more, 4) == cudaErrorStreamCaptureUnsupported);
  std::vector<int> pageable(32);
  CHECK_THROWS_WITH(cudaMemcpyAsync(in, pageable.data(), 32 * sizeof(int), cudaMemcpyHostToDevice, s), "pageable");
  CHECK(cudaStreamEndCapture(s, &graph) == cudaErrorStreamCaptureInvalidated);
  cudaGetLastError();
  cudaStreamDestroy(s);
  cudaFreeHost(pinned);
  cudaFree(in);
  cudaFree(out);
}

MINI_TEST_MAIN
