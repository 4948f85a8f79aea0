#pragma once
// A CUDA emulator for the front-end's kernels, so that their code — indexing, the warps'
// shuffles and barriers, shared memory, the host's launches and copies — runs on the CPU in
// every CI run, where no GPU exists.
//
// Each CUDA thread is a fiber on one OS thread. The threads of a block run one at a time,
// each until it reaches a warp barrier (__syncwarp, __shfl_xor_sync) or a block barrier
// (__syncthreads) or returns; a barrier resolves once every thread it names has reached it.
// That is one legal schedule of the GPU's (and a harsh one: a lane runs as far as it can
// before the next starts, so a missing barrier shows as a wrong result), and the order of
// the lanes can be reversed to try another. Beyond running the code it checks what a GPU
// would punish and a CPU would forgive:
//   - launches: empty grids, blocks of more than 1024 threads, more than 48 KiB of dynamic
//     shared memory (the default limit), a kernel argument that is a host pointer;
//   - barriers: a lane that exits while others wait for it, lanes that can never meet
//     (deadlock), a shuffle reading a lane outside its mask;
//   - memory: device buffers come from the heap (so AddressSanitizer sees every access past
//     their ends) and start poisoned with 0xFF bytes (NaN as floats), as does shared memory;
//     copies are checked against the allocations they name.
// It also counts what crosses the bus (bytes each way, asynchronous copies from pageable
// host memory) so tests can hold the engine to "only feature lists come back".
//
// Graphs are captured from a stream (launches and copies recorded, not run; what a capture may
// not contain — a wait, an allocation, a copy from pageable memory — invalidates it, as on a
// GPU) and replayed in order by cudaGraphLaunch.
//
// Not emulated: concurrency between streams (launches and copies run at once, in program
// order), timing, texture/constant memory, static __shared__ arrays, atomics across OS threads.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>

struct dim3 {
  unsigned x = 1, y = 1, z = 1;
  constexpr dim3(unsigned vx = 1, unsigned vy = 1, unsigned vz = 1) : x(vx), y(vy), z(vz) {}
};

namespace cuemu {

/// The built-in variables of the running CUDA thread.
struct ThreadContext {
  dim3 thread_idx, block_idx, block_dim, grid_dim;
};
const ThreadContext& current();
/// The running block's dynamic shared memory.
void* dynamicShared();

// Barriers, called from a kernel's thread.
std::uint32_t shuffleXor(unsigned mask, std::uint32_t bits, int lane_mask, int width);
void syncWarp(unsigned mask);
void syncThreads();

enum class LaneOrder { Forward, Reverse };
/// The order in which a block's threads are run between barriers (Forward by default).
void setLaneOrder(LaneOrder order);

/// What has crossed the emulated bus since resetStats().
struct Stats {
  std::size_t launches = 0;
  std::size_t threads = 0;
  std::size_t copies = 0;   ///< cudaMemcpy*Async calls
  std::size_t memsets = 0;  ///< cudaMemsetAsync calls
  std::size_t waits = 0;    ///< cudaStreamSynchronize and cudaEventSynchronize calls
  std::size_t events = 0;   ///< cudaEventRecord calls
  std::size_t graph_launches = 0;  ///< cudaGraphLaunch calls
  std::size_t graph_nodes = 0;     ///< kernels and copies run by those graphs (not calls of their own)
  std::size_t bytes_to_device = 0;
  std::size_t bytes_to_host = 0;
  std::size_t bytes_device_to_device = 0;
  std::size_t pageable_async_copies = 0;   ///< async host<->device copies whose host side is not pinned
  std::size_t device_bytes_allocated = 0;  ///< currently held by cudaMalloc
};
Stats stats();
void resetStats();

bool isDevicePointer(const void* p);
/// The flags cudaSetDeviceFlags set (before the device's context existed; later calls fail
/// with cudaErrorSetOnActiveProcess, as older runtimes do).
unsigned deviceFlags();
constexpr unsigned kScheduleBlockingSync = 0x04;  ///< cudaDeviceScheduleBlockingSync

namespace detail {
/// Runs `body(arg)` once per thread of the grid, block after block (`graph_node`: as a node of
/// a graph being launched, not a launch call of its own).
void runGrid(const char* kernel, dim3 grid, dim3 block, std::size_t shared_bytes, void (*body)(void*), void* arg,
             bool graph_node);
/// Whether `stream` is being captured into a graph: launches and copies on it are then recorded
/// as the graph's nodes instead of run.
bool capturing(const void* stream);
/// Records a launch into the graph `stream` is captured into, if the launch is one a GPU would
/// take (else, as a GPU does, the capture is invalidated and the error left for cudaGetLastError).
void captureLaunch(const void* stream, const char* kernel, dim3 grid, dim3 block, std::size_t shared_bytes,
                   std::function<void()> node);
/// Throws std::logic_error naming the kernel and argument where `p` is neither null nor device memory.
void checkKernelPointer(const char* kernel, std::size_t index, const void* p);
}  // namespace detail

/// `MCVIO_LAUNCH(kernel, grid, block, shared, stream)(args...)`: runs the kernel over the grid
/// with copies of the arguments, as a launch passes them by value.
template <typename... P>
class Launcher {
 public:
  template <typename S>
  Launcher(const char* name, void (*kernel)(P...), dim3 grid, dim3 block, std::size_t shared, S stream)
      : name_(name), kernel_(kernel), grid_(grid), block_(block), shared_(shared), stream_(static_cast<const void*>(stream)) {}

  void operator()(P... args) const {
    auto copy = std::make_shared<std::tuple<P...>>(args...);
    checkPointers(*copy, std::index_sequence_for<P...>{});
    if (detail::capturing(stream_)) {
      detail::captureLaunch(stream_, name_, grid_, block_, shared_,
                            [name = name_, kernel = kernel_, grid = grid_, block = block_, shared = shared_, copy] {
                              run(name, kernel, grid, block, shared, *copy, true);
                            });
      return;
    }
    run(name_, kernel_, grid_, block_, shared_, *copy, false);
  }

 private:
  static void run(const char* name, void (*kernel)(P...), dim3 grid, dim3 block, std::size_t shared, std::tuple<P...>& args,
                  bool graph_node) {
    struct Job {
      void (*kernel)(P...);
      std::tuple<P...>* args;
    } job{kernel, &args};
    detail::runGrid(
        name, grid, block, shared,
        [](void* j) {
          auto* jb = static_cast<Job*>(j);
          std::apply(jb->kernel, *jb->args);  // by value: each thread gets its own copies
        },
        &job, graph_node);
  }

  template <typename Tuple, std::size_t... I>
  void checkPointers(const Tuple& t, std::index_sequence<I...>) const {
    (checkOne(I, std::get<I>(t)), ...);
  }
  template <typename T>
  void checkOne(std::size_t index, const T& v) const {
    if constexpr (std::is_pointer_v<T>) detail::checkKernelPointer(name_, index, static_cast<const void*>(v));
  }

  const char* name_;
  void (*kernel_)(P...);
  dim3 grid_, block_;
  std::size_t shared_;
  const void* stream_;
};
template <typename S, typename... P>
Launcher(const char*, void (*)(P...), dim3, dim3, std::size_t, S) -> Launcher<P...>;

}  // namespace cuemu
