// The CUDA emulator (emulator.hpp): fibers for the threads of a block, the barriers that
// schedule them, and the runtime's memory, copies, streams and events.
#include "cuda_runtime.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

// On x86-64 and 64-bit ARM fibers switch in a few instructions; elsewhere (or with
// CUEMU_PORTABLE_SWITCH) ucontext does, at a system call per switch (~50 times slower).
#if defined(__x86_64__) && !defined(CUEMU_PORTABLE_SWITCH)
#define CUEMU_ASM_SWITCH 1
#elif defined(__aarch64__) && !defined(CUEMU_PORTABLE_SWITCH)
#define CUEMU_ASM_SWITCH 2
#else
#define CUEMU_ASM_SWITCH 0
#include <ucontext.h>
#endif

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/asan_interface.h>
#include <sanitizer/common_interface_defs.h>
#define CUEMU_ASAN 1
#endif

#if CUEMU_ASM_SWITCH
// cuemu_switch(save, load): saves the callee-saved registers on the current stack, stores
// the stack pointer in *save, continues on `load` and restores the same from there. A new
// fiber's stack is laid out as if it had called cuemu_switch, returning into
// cuemu_fiber_start, which calls the fiber's entry with its argument (both in saved registers).
extern "C" void cuemu_switch(void** save, void* load);
extern "C" void cuemu_fiber_start();
#endif
#if CUEMU_ASM_SWITCH == 1
// x86-64: rbp, rbx, r12-r15 and the SSE/x87 control words; entry in r13, argument in r12.
asm(R"(
  .text
  .p2align 4
  .globl cuemu_switch
  .type cuemu_switch, @function
cuemu_switch:
  pushq %rbp
  pushq %rbx
  pushq %r12
  pushq %r13
  pushq %r14
  pushq %r15
  subq $8, %rsp
  stmxcsr (%rsp)
  fnstcw 4(%rsp)
  movq %rsp, (%rdi)
  movq %rsi, %rsp
  ldmxcsr (%rsp)
  fldcw 4(%rsp)
  addq $8, %rsp
  popq %r15
  popq %r14
  popq %r13
  popq %r12
  popq %rbx
  popq %rbp
  ret
  .size cuemu_switch, .-cuemu_switch

  .p2align 4
  .globl cuemu_fiber_start
  .type cuemu_fiber_start, @function
cuemu_fiber_start:
  movq %r12, %rdi
  callq *%r13
  ud2
  .size cuemu_fiber_start, .-cuemu_fiber_start
)");
#elif CUEMU_ASM_SWITCH == 2
// 64-bit ARM: x19-x30 and d8-d15 in a 160-byte frame; argument in x19, entry in x20.
asm(R"(
  .text
  .p2align 4
  .globl cuemu_switch
  .type cuemu_switch, %function
cuemu_switch:
  sub sp, sp, #160
  stp x19, x20, [sp, #0]
  stp x21, x22, [sp, #16]
  stp x23, x24, [sp, #32]
  stp x25, x26, [sp, #48]
  stp x27, x28, [sp, #64]
  stp x29, x30, [sp, #80]
  stp d8, d9, [sp, #96]
  stp d10, d11, [sp, #112]
  stp d12, d13, [sp, #128]
  stp d14, d15, [sp, #144]
  mov x2, sp
  str x2, [x0]
  mov sp, x1
  ldp x19, x20, [sp, #0]
  ldp x21, x22, [sp, #16]
  ldp x23, x24, [sp, #32]
  ldp x25, x26, [sp, #48]
  ldp x27, x28, [sp, #64]
  ldp x29, x30, [sp, #80]
  ldp d8, d9, [sp, #96]
  ldp d10, d11, [sp, #112]
  ldp d12, d13, [sp, #128]
  ldp d14, d15, [sp, #144]
  add sp, sp, #160
  ret
  .size cuemu_switch, .-cuemu_switch

  .p2align 4
  .globl cuemu_fiber_start
  .type cuemu_fiber_start, %function
cuemu_fiber_start:
  mov x0, x19
  blr x20
  brk #0
  .size cuemu_fiber_start, .-cuemu_fiber_start
)");
#endif

namespace cuemu {
namespace {

// Large enough for the kernels' local arrays and AddressSanitizer's red zones around them.
constexpr std::size_t kStackBytes = 256 * 1024;
constexpr std::size_t kMaxSharedBytes = 48 * 1024;
constexpr unsigned kMaxThreadsPerBlock = 1024;

struct Stack {
  char* base = nullptr;  // lowest address; its first page is a guard
  std::size_t size = 0;
};

// Stacks are reused: a thread that returns without waiting gives its stack to the next one,
// so kernels without barriers run on one warm stack.
class StackPool {
 public:
  ~StackPool() {
    for (auto& s : free_) munmap(s.base, s.size);
  }
  Stack get() {
    if (!free_.empty()) {
      const Stack s = free_.back();
      free_.pop_back();
      return s;
    }
    const std::size_t page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    void* p = mmap(nullptr, kStackBytes + page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::runtime_error("CUDA emulator: no memory for a thread's stack");
    mprotect(p, page, PROT_NONE);  // an overflow faults instead of writing over a neighbour
    return Stack{static_cast<char*>(p), kStackBytes + page};
  }
  void put(Stack s) { free_.push_back(s); }

 private:
  std::vector<Stack> free_;
};

enum class State : std::uint8_t { Ready, AtShuffle, AtWarpSync, AtBlockSync, Done };

const char* stateName(State s) {
  switch (s) {
    case State::Ready:
      return "ready";
    case State::AtShuffle:
      return "at __shfl_xor_sync";
    case State::AtWarpSync:
      return "at __syncwarp";
    case State::AtBlockSync:
      return "at __syncthreads";
    case State::Done:
      return "returned";
  }
  return "?";
}

// Where a switch left off: the saved stack pointer (or ucontext).
struct Context {
  void* sp = nullptr;
#if !CUEMU_ASM_SWITCH
  ucontext_t uc{};
#endif
};

// Leaves `from` for `to`. AddressSanitizer is told of the stack that comes next (`to_bottom`,
// `to_size`) and keeps `from`'s fake frames in *fake (fake null: `from` never comes back);
// back in `from`, it reports the stack it came from in *came_bottom / *came_size, if asked.
void jump(Context& from, const Context& to, void** fake, const void* to_bottom, std::size_t to_size,
          const void** came_bottom, std::size_t* came_size) {
#if CUEMU_ASAN
  __sanitizer_start_switch_fiber(fake, to_bottom, to_size);
#else
  (void)to_bottom, (void)to_size, (void)came_bottom, (void)came_size;
#endif
#if CUEMU_ASM_SWITCH
  cuemu_switch(&from.sp, to.sp);
#else
  swapcontext(&from.uc, &to.uc);
#endif
#if CUEMU_ASAN
  __sanitizer_finish_switch_fiber(fake ? *fake : nullptr, came_bottom, came_size);
#else
  (void)fake;
#endif
}

struct Fiber {
  Context context;
  Stack stack;
  ThreadContext ctx;
  int lane = 0;
  State state = State::Ready;
  bool started = false;
  unsigned mask = 0;
  std::uint32_t value = 0, result = 0;
  int lane_mask = 0, width = 32;
  void* fake_stack = nullptr;  // AddressSanitizer's, while switched out
};

struct Scheduler {
  Context context;
  const char* kernel = "";
  void (*body)(void*) = nullptr;
  void* arg = nullptr;
  std::vector<Fiber> fibers;
  std::vector<unsigned char> shared;
  Fiber* running = nullptr;
  std::exception_ptr error;
  StackPool stacks;
  const void* main_bottom = nullptr;
  std::size_t main_size = 0;
  void* main_fake = nullptr;
};

thread_local Scheduler* t_sched = nullptr;
// MCVIO_CUDA_EMULATOR_LANES=reverse runs a block's threads last to first.
LaneOrder orderFromEnvironment() {
  const char* v = std::getenv("MCVIO_CUDA_EMULATOR_LANES");
  return v && std::string(v) == "reverse" ? LaneOrder::Reverse : LaneOrder::Forward;
}
thread_local LaneOrder t_order = orderFromEnvironment();
thread_local cudaError_t t_last_error = cudaSuccess;

Scheduler& scheduler() {
  thread_local Scheduler s;
  return s;
}

Fiber& runningFiber(const char* what) {
  if (!t_sched || !t_sched->running)
    throw std::logic_error(std::string("CUDA emulator: ") + what + " called outside a kernel");
  return *t_sched->running;
}

void switchToScheduler(Fiber& f, bool exiting) {
  Scheduler& s = *t_sched;
  jump(f.context, s.context, exiting ? nullptr : &f.fake_stack, s.main_bottom, s.main_size, &s.main_bottom,
       &s.main_size);
}

void cuemuFiberMain(Fiber* f) {
  Scheduler& s = *t_sched;
#if CUEMU_ASAN
  __sanitizer_finish_switch_fiber(nullptr, &s.main_bottom, &s.main_size);
#endif
  try {
    s.body(s.arg);
  } catch (...) {
    if (!s.error) s.error = std::current_exception();
  }
  f->state = State::Done;
  switchToScheduler(*f, true);
  std::abort();  // a returned thread is never resumed
}

#if !CUEMU_ASM_SWITCH
void ucontextEntry(unsigned hi, unsigned lo) {
  cuemuFiberMain(reinterpret_cast<Fiber*>((static_cast<std::uintptr_t>(hi) << 32) | lo));
}
#endif

void resume(Scheduler& s, Fiber& f) {
  if (!f.started) {
    f.started = true;
    f.stack = s.stacks.get();
    char* top = f.stack.base + f.stack.size;
#if CUEMU_ASM_SWITCH == 1
    // The frame cuemu_switch pops: control words, r15, r14, r13, r12, rbx, rbp, return address.
    // The return address sits 8 bytes below a 16-byte boundary, so cuemu_fiber_start calls
    // with the stack aligned as the ABI wants.
    auto* frame = reinterpret_cast<std::uint64_t*>(top - 24) - 7;
    std::uint32_t mxcsr = 0;
    std::uint16_t fpcw = 0;
    asm volatile("stmxcsr %0" : "=m"(mxcsr));
    asm volatile("fnstcw %0" : "=m"(fpcw));
    frame[0] = static_cast<std::uint64_t>(mxcsr) | (static_cast<std::uint64_t>(fpcw) << 32);
    frame[1] = frame[2] = 0;                                         // r15, r14
    frame[3] = reinterpret_cast<std::uint64_t>(&cuemuFiberMain);     // r13: entry
    frame[4] = reinterpret_cast<std::uint64_t>(&f);                  // r12: its argument
    frame[5] = frame[6] = 0;                                         // rbx, rbp
    frame[7] = reinterpret_cast<std::uint64_t>(&cuemu_fiber_start);  // return address
    f.context.sp = frame;
#elif CUEMU_ASM_SWITCH == 2
    // x19 (argument), x20 (entry), x21-x28, x29 (frame pointer: none), x30 (return into
    // cuemu_fiber_start), d8-d15; the stack pointer ends at the 16-byte aligned top.
    auto* frame = reinterpret_cast<std::uint64_t*>(top) - 20;
    std::fill(frame, frame + 20, std::uint64_t{0});
    frame[0] = reinterpret_cast<std::uint64_t>(&f);
    frame[1] = reinterpret_cast<std::uint64_t>(&cuemuFiberMain);
    frame[11] = reinterpret_cast<std::uint64_t>(&cuemu_fiber_start);
    f.context.sp = frame;
#else
    ucontext_t& uc = f.context.uc;
    getcontext(&uc);
    uc.uc_stack.ss_sp = f.stack.base;
    uc.uc_stack.ss_size = f.stack.size;
    uc.uc_link = nullptr;
    const auto bits = reinterpret_cast<std::uintptr_t>(&f);
    makecontext(&uc, reinterpret_cast<void (*)()>(&ucontextEntry), 2, static_cast<unsigned>(bits >> 32),
                static_cast<unsigned>(bits & 0xffffffffu));
    (void)top;
#endif
  }
  s.running = &f;
  jump(s.context, f.context, &s.main_fake, f.stack.base, f.stack.size, nullptr, nullptr);
  s.running = nullptr;
}

void releaseStack(Scheduler& s, Fiber& f, bool abandoned) {
  if (!f.stack.base) return;
#if CUEMU_ASAN
  // An abandoned thread's frames are still poisoned; the next thread must not inherit them.
  if (abandoned) __asan_unpoison_memory_region(f.stack.base, f.stack.size);
#else
  (void)abandoned;
#endif
  s.stacks.put(f.stack);
  f.stack = Stack{};
}

[[noreturn]] void fail(const Scheduler& s, const ThreadContext& where, const std::string& what) {
  std::ostringstream m;
  m << "CUDA emulator: kernel " << s.kernel << ", block (" << where.block_idx.x << "," << where.block_idx.y << ","
    << where.block_idx.z << "): " << what;
  throw std::logic_error(m.str());
}

bool inMask(unsigned mask, int lane) {
  return lane < 32 && (mask >> lane) & 1u;
}

// Resolves every barrier of warp `w` whose named lanes have all arrived. True if any did.
bool resolveWarp(Scheduler& s, std::size_t first, std::size_t count) {
  bool any = false;
  for (std::size_t k = 0; k < count; ++k) {
    Fiber& f = s.fibers[first + k];
    if (f.state != State::AtShuffle && f.state != State::AtWarpSync) continue;
    bool ready = true;
    for (int j = 0; j < 32 && ready; ++j) {
      if (!inMask(f.mask, j)) continue;
      if (static_cast<std::size_t>(j) >= count)
        fail(s, f.ctx,
             "lane " + std::to_string(f.lane) + "'s mask names lane " + std::to_string(j) +
                 ", which this block's last warp does not have");
      const Fiber& g = s.fibers[first + static_cast<std::size_t>(j)];
      if (g.state == State::Done)
        fail(s, f.ctx,
             "lane " + std::to_string(f.lane) + " waits " + stateName(f.state) + " for lane " + std::to_string(j) +
                 ", which has returned (undefined on a GPU)");
      ready = g.state == f.state && g.mask == f.mask;
    }
    if (!ready) continue;
    // Everyone named has arrived at the same barrier with the same mask: release them.
    for (int j = 0; j < 32; ++j) {
      if (!inMask(f.mask, j)) continue;
      Fiber& g = s.fibers[first + static_cast<std::size_t>(j)];
      if (g.state == State::AtShuffle) {
        int src = j ^ g.lane_mask;
        if (src >= (j / g.width + 1) * g.width) src = j;  // a later group's lane: own value
        if (!inMask(g.mask, src))
          fail(s, g.ctx,
               "lane " + std::to_string(j) + " shuffles from lane " + std::to_string(src) + ", outside its mask");
        g.result = s.fibers[first + static_cast<std::size_t>(src)].value;
      }
    }
    for (int j = 0; j < 32; ++j)
      if (inMask(f.mask, j)) s.fibers[first + static_cast<std::size_t>(j)].state = State::Ready;
    any = true;
  }
  return any;
}

std::string describeBlock(const Scheduler& s) {
  std::ostringstream m;
  std::map<std::string, std::vector<int>> by_state;
  for (std::size_t i = 0; i < s.fibers.size(); ++i)
    by_state[stateName(s.fibers[i].state)].push_back(static_cast<int>(i));
  for (const auto& [name, ids] : by_state) {
    m << " threads " << name << ":";
    for (std::size_t k = 0; k < ids.size() && k < 8; ++k) m << ' ' << ids[k];
    if (ids.size() > 8) m << " ... (" << ids.size() << ")";
    m << ';';
  }
  return m.str();
}

void runBlock(Scheduler& s, dim3 grid, dim3 block, dim3 block_idx) {
  const std::size_t n = static_cast<std::size_t>(block.x) * block.y * block.z;
  s.fibers.assign(n, Fiber{});
  for (std::size_t i = 0; i < n; ++i) {
    Fiber& f = s.fibers[i];
    const auto li = static_cast<unsigned>(i);
    f.ctx.thread_idx = dim3(li % block.x, (li / block.x) % block.y, li / (block.x * block.y));
    f.ctx.block_idx = block_idx;
    f.ctx.block_dim = block;
    f.ctx.grid_dim = grid;
    f.lane = static_cast<int>(i % 32);
  }
  std::fill(s.shared.begin(), s.shared.end(), static_cast<unsigned char>(0xff));  // uninitialised on a GPU
  std::size_t remaining = n;
  auto abandon = [&] {
    for (auto& f : s.fibers) releaseStack(s, f, true);
  };
  while (remaining > 0) {
    for (std::size_t k = 0; k < n; ++k) {
      Fiber& f = s.fibers[t_order == LaneOrder::Forward ? k : n - 1 - k];
      if (f.state != State::Ready) continue;
      resume(s, f);
      if (f.state == State::Done) {
        releaseStack(s, f, false);
        --remaining;
      }
      if (s.error) {
        abandon();
        std::rethrow_exception(std::exchange(s.error, nullptr));
      }
    }
    if (remaining == 0) break;
    // Every thread left waits at a barrier: release what can be released.
    bool progress = false;
    try {
      for (std::size_t first = 0; first < n; first += 32)
        progress |= resolveWarp(s, first, std::min<std::size_t>(32, n - first));
    } catch (...) {
      abandon();
      throw;
    }
    if (!progress) {
      const bool all_at_block = std::all_of(s.fibers.begin(), s.fibers.end(), [](const Fiber& f) {
        return f.state == State::Done || f.state == State::AtBlockSync;
      });
      if (all_at_block) {
        for (auto& f : s.fibers)
          if (f.state == State::AtBlockSync) f.state = State::Ready;
        progress = true;
      }
    }
    if (!progress) {
      const std::string why = "deadlock:" + describeBlock(s);
      const ThreadContext where = s.fibers.front().ctx;
      abandon();
      fail(s, where, why);
    }
  }
}

struct Allocation {
  std::size_t size;
  bool device;  // else pinned host memory
};

// A graph: its nodes in the order they were captured (each stream's work runs in order, and
// the engine captures one stream at a time, so the order is the dependency).
struct Graph {
  std::vector<std::function<void()>> nodes;
};
struct Capture {
  std::shared_ptr<Graph> graph = std::make_shared<Graph>();
  cudaStreamCaptureMode mode = cudaStreamCaptureModeGlobal;
  std::thread::id thread;
  bool invalidated = false;
};

struct Runtime {
  std::mutex m;
  std::map<const unsigned char*, Allocation> allocations;  // by start address
  std::set<const void*> streams, events;
  std::map<const void*, Capture> captures;  // by stream
  std::map<const void*, std::shared_ptr<Graph>> graphs, execs;
  Stats stats;
};
Runtime& runtime() {
  static Runtime r;
  return r;
}

// Whether [p, p + bytes) lies inside one allocation of device memory (`device`) or of pinned
// host memory.
bool inAllocation(const void* p, std::size_t bytes, bool device) {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  const auto* c = static_cast<const unsigned char*>(p);
  auto it = r.allocations.upper_bound(c);
  if (it == r.allocations.begin()) return false;
  --it;
  return c >= it->first && c + bytes <= it->first + it->second.size && it->second.device == device;
}
bool isDeviceRange(const void* p, std::size_t bytes) {
  return inAllocation(p, bytes, true);
}
bool isPinned(const void* p, std::size_t bytes) {
  return inAllocation(p, bytes, false);
}

std::string hexAddress(const void* p) {
  std::ostringstream m;
  m << p;
  return m.str();
}

// Checks one side of a copy: device memory where the kind says device, host memory otherwise.
void checkSide(const char* call, const char* side, const void* p, std::size_t bytes, bool device) {
  if (bytes == 0) return;
  if (device) {
    if (!isDeviceRange(p, bytes))
      throw std::logic_error(std::string("CUDA emulator: ") + call + ": the " + side + " range " + hexAddress(p) +
                             " + " + std::to_string(bytes) + " bytes is not inside one device allocation");
  } else if (isDevicePointer(p)) {
    throw std::logic_error(std::string("CUDA emulator: ") + call + ": the " + side + " " + hexAddress(p) +
                           " is device memory, but the copy's kind says host");
  }
}

void countCopy(cudaMemcpyKind kind, std::size_t bytes, const void* host_side, bool graph_node = false) {
  Runtime& r = runtime();
  const bool pageable = kind != cudaMemcpyDeviceToDevice && bytes > 0 && !isPinned(host_side, 1);
  std::lock_guard<std::mutex> lock(r.m);
  ++(graph_node ? r.stats.graph_nodes : r.stats.copies);
  if (kind == cudaMemcpyHostToDevice) r.stats.bytes_to_device += bytes;
  if (kind == cudaMemcpyDeviceToHost) r.stats.bytes_to_host += bytes;
  if (kind == cudaMemcpyDeviceToDevice) r.stats.bytes_device_to_device += bytes;
  if (pageable) ++r.stats.pageable_async_copies;
}

// Every failing call leaves its error for cudaGetLastError, as the runtime does.
cudaError_t record(cudaError_t e) {
  if (e != cudaSuccess) t_last_error = e;
  return e;
}

// What a capture may not contain. A call made while this thread captures in global or
// thread-local mode that a capture forbids (a wait, an allocation) invalidates the capture
// and fails, as the runtime's do; `stream`, if given, is checked for being captured itself.
cudaError_t forbiddenInCapture(const void* stream) {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  bool hit = false;
  for (auto& [s, c] : r.captures)
    if ((stream && s == stream) || (c.mode != cudaStreamCaptureModeRelaxed && c.thread == std::this_thread::get_id())) {
      c.invalidated = true;
      hit = true;
    }
  return hit ? cudaErrorStreamCaptureUnsupported : cudaSuccess;
}

// Adds a node to the capture of `stream`.
void addNode(const void* stream, std::function<void()> node) {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  r.captures.at(stream).graph->nodes.push_back(std::move(node));
}

void invalidateCapture(const void* stream) {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  if (auto it = r.captures.find(stream); it != r.captures.end()) it->second.invalidated = true;
}

// The device's flags, and whether its context exists yet (the first allocation, stream or
// event makes it): a runtime may refuse flags for an active device.
// MCVIO_CUDA_EMULATOR_ACTIVE=1 starts with the context made, as if some other code in the
// process had used the device first.
unsigned g_device_flags = 0;
std::atomic<bool> g_context{std::getenv("MCVIO_CUDA_EMULATOR_ACTIVE") != nullptr};

void count(std::size_t Stats::*counter) {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  ++(r.stats.*counter);
}

// Allocations and frees are not allowed while this thread captures (but in relaxed mode).
cudaError_t allocate(void** p, std::size_t bytes, bool device) {
  if (const auto e = forbiddenInCapture(nullptr); e != cudaSuccess) return e;
  if (!p) return cudaErrorInvalidValue;
  *p = nullptr;
  if (bytes == 0) return cudaSuccess;
  auto* mem = static_cast<unsigned char*>(std::malloc(bytes));  // heap: AddressSanitizer guards its ends
  if (!mem) return cudaErrorMemoryAllocation;
  g_context = true;
  std::memset(mem, 0xff, bytes);  // NaN as floats: what was never written shows
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  r.allocations[mem] = Allocation{bytes, device};
  if (device) r.stats.device_bytes_allocated += bytes;
  *p = mem;
  return cudaSuccess;
}

cudaError_t release(void* p, bool device, const char* call) {
  if (const auto e = forbiddenInCapture(nullptr); e != cudaSuccess) return e;
  if (!p) return cudaSuccess;
  Runtime& r = runtime();
  {
    std::lock_guard<std::mutex> lock(r.m);
    auto it = r.allocations.find(static_cast<unsigned char*>(p));
    if (it == r.allocations.end() || it->second.device != device)
      throw std::logic_error(std::string("CUDA emulator: ") + call + " of " + hexAddress(p) + ", which " +
                             (device ? "cudaMalloc" : "cudaMallocHost") + " did not return");
    if (device) r.stats.device_bytes_allocated -= it->second.size;
    r.allocations.erase(it);
  }
  std::free(p);
  return cudaSuccess;
}

cudaError_t checkHandle(const std::set<const void*>& handles, const void* h, bool null_ok) {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  if (!h) return null_ok ? cudaSuccess : cudaErrorInvalidResourceHandle;
  return handles.count(h) ? cudaSuccess : cudaErrorInvalidResourceHandle;
}

}  // namespace

const ThreadContext& current() {
  return runningFiber("a built-in variable").ctx;
}

void* dynamicShared() {
  runningFiber("dynamic shared memory");
  return t_sched->shared.empty() ? nullptr : t_sched->shared.data();
}

std::uint32_t shuffleXor(unsigned mask, std::uint32_t bits, int lane_mask, int width) {
  Fiber& f = runningFiber("__shfl_xor_sync");
  if (!inMask(mask, f.lane))
    fail(*t_sched, f.ctx, "lane " + std::to_string(f.lane) + " calls __shfl_xor_sync with a mask that leaves it out");
  if (width < 1 || width > 32 || (width & (width - 1)) != 0)
    fail(*t_sched, f.ctx, "__shfl_xor_sync width " + std::to_string(width) + " is not a power of two up to 32");
  f.state = State::AtShuffle;
  f.mask = mask;
  f.value = bits;
  f.lane_mask = lane_mask;
  f.width = width;
  switchToScheduler(f, false);
  return f.result;
}

void syncWarp(unsigned mask) {
  Fiber& f = runningFiber("__syncwarp");
  if (!inMask(mask, f.lane))
    fail(*t_sched, f.ctx, "lane " + std::to_string(f.lane) + " calls __syncwarp with a mask that leaves it out");
  f.state = State::AtWarpSync;
  f.mask = mask;
  switchToScheduler(f, false);
}

void syncThreads() {
  Fiber& f = runningFiber("__syncthreads");
  f.state = State::AtBlockSync;
  switchToScheduler(f, false);
}

void setLaneOrder(LaneOrder order) {
  t_order = order;
}

Stats stats() {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  return r.stats;
}

void resetStats() {
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  const std::size_t held = r.stats.device_bytes_allocated;
  r.stats = Stats{};
  r.stats.device_bytes_allocated = held;
}

bool isDevicePointer(const void* p) {
  return isDeviceRange(p, 0);
}

unsigned deviceFlags() {
  return g_device_flags;
}

namespace detail {

void checkKernelPointer(const char* kernel, std::size_t index, const void* p) {
  if (!p || isDevicePointer(p)) return;
  throw std::logic_error(std::string("CUDA emulator: kernel ") + kernel + ", argument " + std::to_string(index + 1) +
                         ": " + hexAddress(p) + (isPinned(p, 0) ? " is pinned host memory" : " is host memory") +
                         ", not device memory");
}

namespace {
bool launchable(dim3 grid, dim3 block, std::size_t shared_bytes) {
  const unsigned long long threads = static_cast<unsigned long long>(block.x) * block.y * block.z;
  return !(grid.x == 0 || grid.y == 0 || grid.z == 0 || grid.y > 65535 || grid.z > 65535 || threads == 0 ||
           threads > kMaxThreadsPerBlock || block.z > 64 || shared_bytes > kMaxSharedBytes);
}
}  // namespace

bool capturing(const void* stream) {
  if (!stream) return false;
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  return r.captures.count(stream) > 0;
}

void captureLaunch(const void* stream, const char* kernel, dim3 grid, dim3 block, std::size_t shared_bytes,
                   std::function<void()> node) {
  if (t_sched)
    throw std::logic_error(std::string("CUDA emulator: kernel ") + kernel + " launched from inside a kernel");
  if (!launchable(grid, block, shared_bytes)) {
    t_last_error = cudaErrorInvalidConfiguration;
    invalidateCapture(stream);
    return;
  }
  addNode(stream, std::move(node));
}

void runGrid(const char* kernel, dim3 grid, dim3 block, std::size_t shared_bytes, void (*body)(void*), void* arg,
             bool graph_node) {
  if (t_sched)
    throw std::logic_error(std::string("CUDA emulator: kernel ") + kernel + " launched from inside a kernel");
  const unsigned long long threads = static_cast<unsigned long long>(block.x) * block.y * block.z;
  if (!launchable(grid, block, shared_bytes)) {
    t_last_error = cudaErrorInvalidConfiguration;  // as a launch reports it: at the next cudaGetLastError
    return;
  }
  Scheduler& s = scheduler();
  s.kernel = kernel;
  s.body = body;
  s.arg = arg;
  s.shared.assign(shared_bytes, 0);
  s.error = nullptr;
  t_sched = &s;
  struct Reset {
    ~Reset() { t_sched = nullptr; }
  } reset;
  for (unsigned z = 0; z < grid.z; ++z)
    for (unsigned y = 0; y < grid.y; ++y)
      for (unsigned x = 0; x < grid.x; ++x) runBlock(s, grid, block, dim3(x, y, z));
  Runtime& r = runtime();
  std::lock_guard<std::mutex> lock(r.m);
  ++(graph_node ? r.stats.graph_nodes : r.stats.launches);
  r.stats.threads += static_cast<std::size_t>(threads) * grid.x * grid.y * grid.z;
}

}  // namespace detail
}  // namespace cuemu

// ---- The runtime API ---------------------------------------------------------------------

using cuemu::checkHandle;

cudaError_t cudaGetDeviceCount(int* count) {
  if (!count) return cuemu::record(cudaErrorInvalidValue);
  *count = 1;
  return cudaSuccess;
}
cudaError_t cudaSetDeviceFlags(unsigned flags) {
  // As runtimes before CUDA 12 did (and the strictest case for the engine): flags only for a
  // device whose context does not exist yet.
  if (cuemu::g_context) return cuemu::record(cudaErrorSetOnActiveProcess);
  cuemu::g_device_flags = flags;
  return cudaSuccess;
}
cudaError_t cudaGetLastError() {
  return std::exchange(cuemu::t_last_error, cudaSuccess);
}
const char* cudaGetErrorString(cudaError_t e) {
  switch (e) {
    case cudaSuccess:
      return "no error";
    case cudaErrorInvalidValue:
      return "invalid argument";
    case cudaErrorMemoryAllocation:
      return "out of memory";
    case cudaErrorInvalidConfiguration:
      return "invalid configuration argument";
    case cudaErrorInvalidResourceHandle:
      return "invalid resource handle";
    case cudaErrorSetOnActiveProcess:
      return "cannot set while device is active in this process";
    case cudaErrorIllegalState:
      return "the operation is not permitted in the current state";
    case cudaErrorStreamCaptureUnsupported:
      return "operation not permitted when stream is capturing";
    case cudaErrorStreamCaptureInvalidated:
      return "operation failed due to a previous error during capture";
  }
  return "unknown error";
}
cudaError_t cudaMalloc(void** p, std::size_t bytes) {
  return cuemu::record(cuemu::allocate(p, bytes, true));
}
cudaError_t cudaFree(void* p) {
  return cuemu::record(cuemu::release(p, true, "cudaFree"));
}
cudaError_t cudaMallocHost(void** p, std::size_t bytes) {
  return cuemu::record(cuemu::allocate(p, bytes, false));
}
cudaError_t cudaFreeHost(void* p) {
  return cuemu::record(cuemu::release(p, false, "cudaFreeHost"));
}

namespace {
// On a captured stream a copy becomes a node; its host side must be pinned there.
bool capturedCopy(cudaStream_t s, cudaMemcpyKind kind, const void* host_side, std::size_t bytes,
                  std::function<void()> copy) {
  if (!cuemu::detail::capturing(s)) return false;
  if (kind != cudaMemcpyDeviceToDevice && bytes > 0 && !cuemu::isPinned(host_side, 1)) {
    cuemu::invalidateCapture(s);
    throw std::logic_error("CUDA emulator: a copy from pageable host memory cannot be captured into a graph");
  }
  cuemu::addNode(s, std::move(copy));
  return true;
}

bool copyKind(cudaMemcpyKind kind) {
  return kind == cudaMemcpyHostToDevice || kind == cudaMemcpyDeviceToHost || kind == cudaMemcpyDeviceToDevice;
}

// A checked copy's data movement: now, or as a node of the stream's capture; counted either way.
void copyOrCapture(cudaStream_t s, cudaMemcpyKind kind, const void* host_side, std::size_t bytes,
                   std::function<void()> move) {
  auto run = [=](bool graph_node) {
    move();
    cuemu::countCopy(kind, bytes, host_side, graph_node);
  };
  if (!capturedCopy(s, kind, host_side, bytes, [run] { run(true); })) run(false);
}
}  // namespace

cudaError_t cudaMemcpyAsync(void* dst, const void* src, std::size_t bytes, cudaMemcpyKind kind, cudaStream_t s) {
  if (const auto e = checkHandle(cuemu::runtime().streams, s, true); e != cudaSuccess) return cuemu::record(e);
  if (!copyKind(kind)) return cuemu::record(cudaErrorInvalidValue);
  cuemu::checkSide("cudaMemcpyAsync", "destination", dst, bytes, kind != cudaMemcpyDeviceToHost);
  cuemu::checkSide("cudaMemcpyAsync", "source", src, bytes, kind != cudaMemcpyHostToDevice);
  copyOrCapture(s, kind, kind == cudaMemcpyHostToDevice ? src : dst, bytes, [=] {
    if (bytes > 0) std::memmove(dst, src, bytes);
  });
  return cudaSuccess;
}

cudaError_t cudaMemcpy2DAsync(void* dst, std::size_t dpitch, const void* src, std::size_t spitch, std::size_t width,
                              std::size_t height, cudaMemcpyKind kind, cudaStream_t s) {
  if (const auto e = checkHandle(cuemu::runtime().streams, s, true); e != cudaSuccess) return cuemu::record(e);
  if (width > dpitch || width > spitch) return cuemu::record(cudaErrorInvalidValue);
  if (!copyKind(kind)) return cuemu::record(cudaErrorInvalidValue);
  if (height == 0 || width == 0) return cudaSuccess;
  cuemu::checkSide("cudaMemcpy2DAsync", "destination", dst, (height - 1) * dpitch + width,
                   kind != cudaMemcpyDeviceToHost);
  cuemu::checkSide("cudaMemcpy2DAsync", "source", src, (height - 1) * spitch + width, kind != cudaMemcpyHostToDevice);
  copyOrCapture(s, kind, kind == cudaMemcpyHostToDevice ? src : dst, width * height, [=] {
    for (std::size_t y = 0; y < height; ++y)
      std::memmove(static_cast<unsigned char*>(dst) + y * dpitch, static_cast<const unsigned char*>(src) + y * spitch,
                   width);
  });
  return cudaSuccess;
}

cudaError_t cudaMemsetAsync(void* dst, int value, std::size_t bytes, cudaStream_t s) {
  if (const auto e = checkHandle(cuemu::runtime().streams, s, true); e != cudaSuccess) return cuemu::record(e);
  cuemu::checkSide("cudaMemsetAsync", "destination", dst, bytes, true);
  auto set = [=] {
    if (bytes > 0) std::memset(dst, value, bytes);
  };
  if (!capturedCopy(s, cudaMemcpyDeviceToDevice, nullptr, 0, [set] {
        set();
        cuemu::count(&cuemu::Stats::graph_nodes);
      })) {
    set();
    cuemu::count(&cuemu::Stats::memsets);
  }
  return cudaSuccess;
}

namespace {
template <typename Handle>
cudaError_t createHandle(std::set<const void*>& handles, Handle* h) {
  if (!h) return cudaErrorInvalidValue;
  cuemu::g_context = true;
  auto* token = new int(0);
  auto& r = cuemu::runtime();
  std::lock_guard<std::mutex> lock(r.m);
  handles.insert(token);
  *h = reinterpret_cast<Handle>(token);
  return cudaSuccess;
}
cudaError_t destroyHandle(std::set<const void*>& handles, const void* h) {
  auto& r = cuemu::runtime();
  std::lock_guard<std::mutex> lock(r.m);
  if (!h || !handles.erase(h)) return cudaErrorInvalidResourceHandle;
  delete static_cast<const int*>(h);
  return cudaSuccess;
}
}  // namespace

cudaError_t cudaStreamCreateWithFlags(cudaStream_t* s, unsigned) {
  return cuemu::record(createHandle(cuemu::runtime().streams, s));
}
cudaError_t cudaStreamDestroy(cudaStream_t s) {
  return cuemu::record(destroyHandle(cuemu::runtime().streams, s));
}
cudaError_t cudaStreamSynchronize(cudaStream_t s) {
  cuemu::count(&cuemu::Stats::waits);
  if (const auto e = cuemu::forbiddenInCapture(s); e != cudaSuccess) return cuemu::record(e);
  return cuemu::record(checkHandle(cuemu::runtime().streams, s, true));
}
cudaError_t cudaEventCreateWithFlags(cudaEvent_t* e, unsigned) {
  return cuemu::record(createHandle(cuemu::runtime().events, e));
}
cudaError_t cudaEventDestroy(cudaEvent_t e) {
  return cuemu::record(destroyHandle(cuemu::runtime().events, e));
}
cudaError_t cudaEventRecord(cudaEvent_t e, cudaStream_t s) {
  cuemu::count(&cuemu::Stats::events);
  // Events inside a capture (graph dependencies on a GPU) are not emulated: refused.
  if (cuemu::detail::capturing(s)) {
    cuemu::invalidateCapture(s);
    return cuemu::record(cudaErrorStreamCaptureUnsupported);
  }
  if (const auto r = checkHandle(cuemu::runtime().streams, s, true); r != cudaSuccess) return cuemu::record(r);
  return cuemu::record(checkHandle(cuemu::runtime().events, e, false));
}
cudaError_t cudaEventSynchronize(cudaEvent_t e) {
  cuemu::count(&cuemu::Stats::waits);
  if (const auto r = cuemu::forbiddenInCapture(nullptr); r != cudaSuccess) return cuemu::record(r);
  return cuemu::record(checkHandle(cuemu::runtime().events, e, false));
}

// ---- Graphs ------------------------------------------------------------------------------

cudaError_t cudaStreamBeginCapture(cudaStream_t s, cudaStreamCaptureMode mode) {
  if (!s || checkHandle(cuemu::runtime().streams, s, false) != cudaSuccess) return cuemu::record(cudaErrorInvalidValue);
  // MCVIO_CUDA_EMULATOR_NO_GRAPHS=1: a runtime that cannot capture, for the engine's fallback.
  if (std::getenv("MCVIO_CUDA_EMULATOR_NO_GRAPHS")) return cuemu::record(cudaErrorStreamCaptureUnsupported);
  auto& r = cuemu::runtime();
  std::lock_guard<std::mutex> lock(r.m);
  if (r.captures.count(s)) return cuemu::record(cudaErrorIllegalState);
  cuemu::Capture c;
  c.mode = mode;
  c.thread = std::this_thread::get_id();
  r.captures.emplace(s, std::move(c));
  return cudaSuccess;
}

cudaError_t cudaStreamEndCapture(cudaStream_t s, cudaGraph_t* graph) {
  if (!graph) return cuemu::record(cudaErrorInvalidValue);
  *graph = nullptr;
  auto& r = cuemu::runtime();
  std::lock_guard<std::mutex> lock(r.m);
  auto it = r.captures.find(s);
  if (it == r.captures.end()) return cuemu::record(cudaErrorIllegalState);
  cuemu::Capture c = std::move(it->second);
  r.captures.erase(it);
  if (c.invalidated) return cuemu::record(cudaErrorStreamCaptureInvalidated);
  *graph = reinterpret_cast<cudaGraph_t>(c.graph.get());
  r.graphs[c.graph.get()] = c.graph;
  return cudaSuccess;
}

cudaError_t cudaGraphInstantiate(cudaGraphExec_t* exec, cudaGraph_t graph, unsigned long long) {
  if (!exec) return cuemu::record(cudaErrorInvalidValue);
  auto& r = cuemu::runtime();
  std::lock_guard<std::mutex> lock(r.m);
  auto it = r.graphs.find(graph);
  if (it == r.graphs.end()) return cuemu::record(cudaErrorInvalidValue);
  auto copy = std::make_shared<cuemu::Graph>(*it->second);  // an executable graph outlives its graph
  r.execs[copy.get()] = copy;
  *exec = reinterpret_cast<cudaGraphExec_t>(copy.get());
  return cudaSuccess;
}

cudaError_t cudaGraphLaunch(cudaGraphExec_t exec, cudaStream_t s) {
  std::shared_ptr<cuemu::Graph> g;
  {
    auto& r = cuemu::runtime();
    std::lock_guard<std::mutex> lock(r.m);
    auto it = r.execs.find(exec);
    if (it == r.execs.end()) return cuemu::record(cudaErrorInvalidValue);
    if (r.captures.count(s)) return cuemu::record(cudaErrorStreamCaptureUnsupported);  // child graphs not emulated
    g = it->second;
    ++r.stats.graph_launches;
  }
  if (checkHandle(cuemu::runtime().streams, s, true) != cudaSuccess)
    return cuemu::record(cudaErrorInvalidResourceHandle);
  for (const auto& node : g->nodes) node();
  return cudaSuccess;
}

cudaError_t cudaGraphDestroy(cudaGraph_t graph) {
  auto& r = cuemu::runtime();
  std::lock_guard<std::mutex> lock(r.m);
  return r.graphs.erase(graph) ? cudaSuccess : cuemu::record(cudaErrorInvalidValue);
}

cudaError_t cudaGraphExecDestroy(cudaGraphExec_t exec) {
  auto& r = cuemu::runtime();
  std::lock_guard<std::mutex> lock(r.m);
  return r.execs.erase(exec) ? cudaSuccess : cuemu::record(cudaErrorInvalidValue);
}
