// The CUDA engine: image pyramid, Harris response + non-maximum suppression + compaction,
// and pyramidal LK with the forward-backward check, all on one stream per engine (one per
// camera, so cameras overlap). The previous pyramid stays on the device; images go up from
// pinned memory; only point lists and corner lists come back. The per-pixel and per-point
// arithmetic is the CPU path's (kernels.hpp), so both compute the same numbers.
#include <cuda_runtime.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "mcvio/frontend/engine.hpp"
#include "mcvio/frontend/image_pyramid.hpp"
#include "mcvio/frontend/kernels.hpp"

// Launches and dynamic shared memory through macros, so that the same source also compiles
// as plain C++ against the CPU emulator (emulation/cuda_runtime.h defines them there).
#ifndef MCVIO_LAUNCH
#define MCVIO_LAUNCH(kernel, grid, block, shared, stream) kernel<<<grid, block, shared, stream>>>
#define MCVIO_DYNAMIC_SHARED(type, name) extern __shared__ type name[]
#endif

namespace mcvio::fe {

namespace {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string("CUDA: ") + what + ": " + cudaGetErrorString(e));
}

constexpr int kB = kPyramidBorder;
constexpr int kMaxWindow = kMaxLkWindow;  // LK and anchor windows (config: 3 to 31)
constexpr int kWarpsPerBlock = 2;
constexpr int kMaxCorners = 1 << 15;

// A padded device image with the same layout as PaddedImage (border kB, replicated).
struct DeviceLevel {
  int width = 0, height = 0, stride = 0;
  std::uint8_t* data = nullptr;  // buffer start (border included)
  __host__ __device__ std::uint8_t* origin() { return data + kB * stride + kB; }
};

__global__ void fillBorderKernel(DeviceLevel l) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x - kB;
  const int y = blockIdx.y * blockDim.y + threadIdx.y - kB;
  if (x >= l.width + kB || y >= l.height + kB) return;
  if (x >= 0 && y >= 0 && x < l.width && y < l.height) return;
  const int cx = min(max(x, 0), l.width - 1), cy = min(max(y, 0), l.height - 1);
  l.origin()[y * l.stride + x] = l.origin()[cy * l.stride + cx];
}

// 5x5 binomial decimation; integer arithmetic identical to the CPU path (bit-exact).
__global__ void pyrDownKernel(DeviceLevel src, DeviceLevel dst) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x, y = blockIdx.y * blockDim.y + threadIdx.y;
  if (x >= dst.width || y >= dst.height) return;
  const std::uint8_t* s = src.origin();
  int rows[5];
  for (int k = 0; k < 5; ++k) {
    const int sy = min(2 * y + k - 2, src.height + 1);
    const std::uint8_t* r = s + sy * src.stride + 2 * x - 2;
    rows[k] = binomial5(r[0], r[1], r[2], r[3], r[4]);  // horizontal first: same integer sum
  }
  dst.origin()[y * dst.stride + x] = static_cast<std::uint8_t>((binomial5(rows[0], rows[1], rows[2], rows[3], rows[4]) + 128) >> 8);
}

__global__ void harrisKernel(DeviceLevel img, int r, float k, int border, float* response, unsigned* max_bits) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x, y = blockIdx.y * blockDim.y + threadIdx.y;
  if (x >= img.width || y >= img.height) return;
  float v = 0.f;
  if (x >= border && y >= border && x < img.width - border && y < img.height - border) {
    float a = 0, b = 0, c = 0;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        float gx, gy;
        sobel(img.origin(), img.stride, x + dx, y + dy, gx, gy);
        a += gx * gx, b += gx * gy, c += gy * gy;
      }
    v = harrisResponse(a, b, c, k);
    if (v > 0) atomicMax(max_bits, __float_as_uint(v));  // non-negative floats order as integers
  }
  response[y * img.width + x] = v;
}

__global__ void nmsKernel(const float* response, int w, int h, int border, int nr, float quality, const unsigned* max_bits,
                          const std::uint8_t* mask, Corner* out, unsigned* count) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x, y = blockIdx.y * blockDim.y + threadIdx.y;
  if (x < border || y < border || x >= w - border || y >= h - border) return;
  const float v = response[y * w + x];
  const float threshold = quality * __uint_as_float(*max_bits);
  if (!(v > 0) || v < threshold) return;
  if (mask && !mask[y * w + x]) return;
  for (int yy = max(border, y - nr); yy <= min(h - border - 1, y + nr); ++yy)
    for (int xx = max(border, x - nr); xx <= min(w - border - 1, x + nr); ++xx) {
      const float u = response[yy * w + xx];
      // Ties go to the first in scan order, as on the CPU.
      if (u > v || (u == v && yy == y && xx < x)) return;
    }
  const unsigned i = atomicAdd(count, 1u);
  if (i < kMaxCorners) out[i] = Corner{static_cast<float>(x), static_cast<float>(y), v};
}

struct LkParams {
  int window, max_iterations;
  float epsilon, coarse_epsilon, min_eigen, max_residual;
};

__device__ float warpSum(float v) {
  for (int o = 16; o > 0; o >>= 1) v += __shfl_xor_sync(0xffffffffu, v, o);
  return v;
}

__device__ bool fits(const DeviceLevel& l, float x, float y, int half) {
  const float lo = -static_cast<float>(kB) + half + 2;
  return x >= lo && y >= lo && x <= l.width - 1 - lo && y <= l.height - 1 - lo;
}

// One warp per point, one launch per level. `est` is in this level's coordinates on entry
// and is left in the next finer level's (or level-0) coordinates.
__global__ void lkLevelKernel(DeviceLevel prev, DeviceLevel next, const Point2f* points, Point2f* est, LkStatus* status,
                              float* residual, int n, int level, LkParams p) {
  MCVIO_DYNAMIC_SHARED(float, shm);
  const int warp = threadIdx.x / 32, lane = threadIdx.x % 32;
  const int i = blockIdx.x * kWarpsPerBlock + warp;
  if (i >= n || status[i] != LkStatus::Tracked) return;
  const int W = p.window, half = W / 2, NW = W * W;
  float* T = shm + warp * 3 * kMaxWindow * kMaxWindow;
  float* GX = T + kMaxWindow * kMaxWindow;
  float* GY = GX + kMaxWindow * kMaxWindow;
  const float scale = 1.0f / static_cast<float>(1 << level);
  const float px = points[i].x * scale, py = points[i].y * scale;
  Point2f q = est[i];
  if (!fits(prev, px, py, half)) {
    if (lane == 0) status[i] = LkStatus::LeftImage;
    return;
  }
  // Template and gradients (central differences of the same bilinear samples as the CPU).
  const BilinearWeights wt = bilinearWeights(px - half - 1, py - half - 1);
  float a = 0, b = 0, c = 0;
  for (int k = lane; k < NW; k += 32) {
    const int ii = k % W, jj = k / W;
    const float t = sampleBilinear(prev.origin(), prev.stride, wt, ii + 1, jj + 1);
    const float gx = 0.5f * (sampleBilinear(prev.origin(), prev.stride, wt, ii + 2, jj + 1) -
                             sampleBilinear(prev.origin(), prev.stride, wt, ii, jj + 1));
    const float gy = 0.5f * (sampleBilinear(prev.origin(), prev.stride, wt, ii + 1, jj + 2) -
                             sampleBilinear(prev.origin(), prev.stride, wt, ii + 1, jj));
    T[k] = t;
    GX[k] = gx;
    GY[k] = gy;
    a += gx * gx, b += gx * gy, c += gy * gy;
  }
  a = warpSum(a), b = warpSum(b), c = warpSum(c);
  __syncwarp();
  // The template made zero-mean, and its sums for the offset-removed residual (lkOffsetError).
  float st = 0;
  for (int k = lane; k < NW; k += 32) st += T[k];
  const float t_mean = warpSum(st) / static_cast<float>(NW);
  LkPhotometry ph;
  for (int k = lane; k < NW; k += 32) {
    const float tz = T[k] - t_mean;
    T[k] = tz;
    ph.gx_sum += GX[k], ph.gy_sum += GY[k], ph.gx_t += GX[k] * tz, ph.gy_t += GY[k] * tz;
  }
  ph.gx_sum = warpSum(ph.gx_sum), ph.gy_sum = warpSum(ph.gy_sum), ph.gx_t = warpSum(ph.gx_t), ph.gy_t = warpSum(ph.gy_t);
  __syncwarp();
  const float min_eigen = p.min_eigen / static_cast<float>(1 << (2 * level));
  LkStatus s = LkStatus::Tracked;
  float mean_abs = 0, md = 0;
  for (int it = 0; it < p.max_iterations; ++it) {
    if (!fits(next, q.x, q.y, half)) {
      s = LkStatus::LeftImage;
      break;
    }
    const BilinearWeights w = bilinearWeights(q.x - half, q.y - half);
    float sd = 0, sx = 0, sy = 0, ab = 0;
    for (int k = lane; k < NW; k += 32) {
      const float d = sampleBilinear(next.origin(), next.stride, w, k % W, k / W) - t_mean;
      sd += d, sx += GX[k] * d, sy += GY[k] * d, ab += fabsf(d - md - T[k]);
    }
    sd = warpSum(sd), sx = warpSum(sx), sy = warpSum(sy), ab = warpSum(ab);
    mean_abs = ab / static_cast<float>(NW);
    float ex, ey;
    lkOffsetError(ph, static_cast<float>(NW), sd, sx, sy, ex, ey, md);
    float dx, dy;
    if (!solveLk(a, b, c, ex, ey, static_cast<float>(NW), min_eigen, dx, dy)) {
      s = LkStatus::LowTexture;
      break;
    }
    q.x -= dx, q.y -= dy;
    if (!isfinite(q.x) || !isfinite(q.y)) {
      s = LkStatus::Diverged;
      break;
    }
    if (lkConverged(dx, dy, level, p.epsilon, p.coarse_epsilon)) break;
  }
  if (s == LkStatus::Tracked && !fits(next, q.x, q.y, half)) s = LkStatus::LeftImage;
  if (lane == 0) {
    status[i] = s;
    if (level > 0) q = Point2f{2.0f * q.x, 2.0f * q.y};
    est[i] = q;
    residual[i] = mean_abs;
  }
}

// Final checks at level 0 (inside the image, residual) and the forward-backward test.
// `back_scale` takes the backward results to level 0 (the level kernel leaves them on the
// level below the finest one it ran).
__global__ void finishKernel(const Point2f* points, const Point2f* est, const Point2f* back, LkStatus* status,
                             const LkStatus* back_status, const float* residual, int n, int width, int height,
                             float max_residual, float fb2, float back_scale) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n || status[i] != LkStatus::Tracked) return;
  const Point2f q = est[i];
  if (q.x < 0 || q.y < 0 || q.x > width - 1 || q.y > height - 1) {
    status[i] = LkStatus::LeftImage;
    return;
  }
  if (residual[i] > max_residual) {
    status[i] = LkStatus::Diverged;
    return;
  }
  if (fb2 > 0) {
    const float dx = back_scale * back[i].x - points[i].x, dy = back_scale * back[i].y - points[i].y;
    if (back_status[i] != LkStatus::Tracked || dx * dx + dy * dy > fb2) status[i] = LkStatus::Diverged;
  }
}

// ---- The anchored refinement (anchor_refine.hpp): one warp per track ------------------------

struct AnchorParams {
  int window, max_iterations;
  float epsilon, max_shift, min_ncc, min_eigen, max_deformation, huber_scale;
};

// Anchors by slot, structure of arrays: per slot `stride` floats of the zero-mean template
// and of its gradients (window side W, W * W used), the Cholesky factor of the 6x6 normal
// matrix, the sums the unweighted iteration needs, the current warp and |t|.
struct AnchorStore {
  int stride = 0;
  float *t = nullptr, *gx = nullptr, *gy = nullptr, *A = nullptr, *t_norm = nullptr;
  double *L = nullptr, *sd = nullptr;  // L: 36 per slot; sd: sum SD (6) then sum SD t (6)
};

__device__ float bilinearAt(const DeviceLevel& img, float x, float y) {
  return sampleBilinear(const_cast<DeviceLevel&>(img).origin(), img.stride, bilinearWeights(x, y), 0, 0);
}

__global__ void makeAnchorKernel(DeviceLevel img, const int* slots, const Point2f* points, int n, AnchorParams p, AnchorStore st,
                                 std::uint8_t* valid) {
  const int warp = threadIdx.x / 32, lane = threadIdx.x % 32;
  const int i = blockIdx.x * kWarpsPerBlock + warp;
  if (i >= n) return;
  const int W = p.window, half = W / 2, NW = W * W, slot = slots[i];
  const Point2f q = points[i];
  const float identity[4] = {1, 0, 0, 1};
  if (lane < 4) st.A[slot * 4 + lane] = identity[lane];
  if (!warpInside(img.width, img.height, q.x, q.y, identity, static_cast<float>(half + 1), 1)) {
    if (lane == 0) valid[i] = 0;
    return;
  }
  float* T = st.t + static_cast<std::size_t>(slot) * st.stride;
  float* GX = st.gx + static_cast<std::size_t>(slot) * st.stride;
  float* GY = st.gy + static_cast<std::size_t>(slot) * st.stride;
  // Samples at whole-pixel offsets from the point, central differences for the gradients.
  float mean = 0;
  for (int k = lane; k < NW; k += 32) {
    const float x = q.x + static_cast<float>(k % W - half), y = q.y + static_cast<float>(k / W - half);
    const float c = bilinearAt(img, x, y);
    T[k] = c;
    GX[k] = 0.5f * (bilinearAt(img, x + 1, y) - bilinearAt(img, x - 1, y));
    GY[k] = 0.5f * (bilinearAt(img, x, y + 1) - bilinearAt(img, x, y - 1));
    mean += c;
  }
  mean = warpSum(mean) / static_cast<float>(NW);
  float tt = 0, h[21] = {}, s[6] = {}, stv[6] = {};
  for (int k = lane; k < NW; k += 32) {
    const float tz = T[k] - mean, u = GX[k], v = GY[k], x = static_cast<float>(k % W - half), y = static_cast<float>(k / W - half);
    T[k] = tz;
    tt += tz * tz;
    const float sd[6] = {u * x, u * y, v * x, v * y, u, v};
    int e = 0;
    for (int r = 0; r < 6; ++r) {
      s[r] += sd[r];
      stv[r] += sd[r] * tz;
      for (int c = 0; c <= r; ++c) h[e++] += sd[r] * sd[c];
    }
  }
  tt = warpSum(tt);
  double H[6][6];
  int e = 0;
  for (int r = 0; r < 6; ++r) {
    s[r] = warpSum(s[r]);
    stv[r] = warpSum(stv[r]);
    for (int c = 0; c <= r; ++c) {
      const double v = warpSum(h[e++]);
      H[r][c] = H[c][r] = v;
    }
  }
  if (lane != 0) return;
  double L[6][6] = {};
  const bool ok = anchorTextured(H, static_cast<double>(NW), p.min_eigen) && cholesky6(H, L) && tt > 0;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) st.L[slot * 36 + r * 6 + c] = L[r][c];
  for (int r = 0; r < 6; ++r) st.sd[slot * 12 + r] = s[r], st.sd[slot * 12 + 6 + r] = stv[r];
  st.t_norm[slot] = sqrtf(tt);
  valid[i] = ok ? 1 : 0;
}

// The iteration of AnchorRefiner::refine, its sums taken by the warp's lanes and its
// arithmetic from kernels.hpp (every lane computes the same scalars).
__global__ void refineAnchorKernel(DeviceLevel img, const int* slots, Point2f* points, int n, AnchorParams p, AnchorStore st,
                                   AnchorResult* results, std::uint8_t* spent) {
  MCVIO_DYNAMIC_SHARED(float, shm);
  const int warp = threadIdx.x / 32, lane = threadIdx.x % 32;
  const int i = blockIdx.x * kWarpsPerBlock + warp;
  if (i >= n) return;
  const int W = p.window, half = W / 2, NW = W * W, slot = slots[i];
  float* S = shm + warp * kMaxWindow * kMaxWindow;
  const float* T = st.t + static_cast<std::size_t>(slot) * st.stride;
  const float* GX = st.gx + static_cast<std::size_t>(slot) * st.stride;
  const float* GY = st.gy + static_cast<std::size_t>(slot) * st.stride;
  double L[6][6];
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) L[r][c] = st.L[slot * 36 + r * 6 + c];
  const float t_norm = st.t_norm[slot];
  const Point2f q = points[i];
  AffineWarp w{st.A[slot * 4], st.A[slot * 4 + 1], st.A[slot * 4 + 2], st.A[slot * 4 + 3], q.x, q.y};
  const double nd = static_cast<double>(NW);
  double ncc = 0;
  AnchorPhotometry ph;
  AnchorResult result = AnchorResult::Refined;
  for (int it = 0; it < p.max_iterations; ++it) {
    const float A[4] = {static_cast<float>(w.a11), static_cast<float>(w.a12), static_cast<float>(w.a21), static_cast<float>(w.a22)};
    const float tx = static_cast<float>(w.tx), ty = static_cast<float>(w.ty);
    if (!warpInside(img.width, img.height, tx, ty, A, static_cast<float>(half), 1)) {
      result = AnchorResult::OutOfImage;
      break;
    }
    __syncwarp();
    for (int k = lane; k < NW; k += 32) {
      const float x = static_cast<float>(k % W - half), y = static_cast<float>(k / W - half);
      S[k] = bilinearAt(img, tx + A[0] * x + A[1] * y, ty + A[2] * x + A[3] * y);
    }
    __syncwarp();
    const float c = S[NW / 2];
    double b[7];
    if (p.huber_scale > 0) {
      if (it == 0) {
        float sd = 0, sdd = 0, sdt = 0;
        for (int k = lane; k < NW; k += 32) {
          const float d = S[k] - c;
          sd += d, sdd += d * d, sdt += d * T[k];
        }
        const double s3[3] = {warpSum(sd), warpSum(sdd), warpSum(sdt)};
        if (!anchorStartPhotometry(s3, nd, c, t_norm, ph)) {
          result = AnchorResult::Singular;
          break;
        }
      }
      const float kh = anchorHuberThreshold(p.huber_scale, ph);
      float gain = static_cast<float>(ph.gain), dm = static_cast<float>(ph.level - c);
      float acc[8] = {};
      for (int k = lane; k < NW; k += 32) {
        const float d = S[k] - c, tv = T[k];
        const float ae = fabsf(gain * (d - dm) - tv);
        const float wt = kh / fmaxf(ae, kh);  // min(1, k / |e|)
        acc[0] += d, acc[1] += d * d, acc[2] += d * tv;
        acc[3] += wt, acc[4] += wt * d, acc[5] += wt * d * d, acc[6] += wt * tv, acc[7] += wt * tv * tv;
      }
      double ws[8];
      for (int m = 0; m < 8; ++m) ws[m] = warpSum(acc[m]);
      if (!anchorUpdatePhotometry(ws, nd, c, t_norm, ph, ncc)) {
        result = AnchorResult::Singular;
        break;
      }
      gain = static_cast<float>(ph.gain), dm = static_cast<float>(ph.level - c);
      const float cv = c + dm;
      float hb[7] = {};
      for (int k = lane; k < NW; k += 32) {
        const float e = gain * (S[k] - cv) - T[k], ae = fabsf(e);
        hb[6] += ae;
        const float we = ae > kh ? (e < 0 ? -kh : kh) : e;
        const float ex = GX[k] * we, ey = GY[k] * we, x = static_cast<float>(k % W - half), y = static_cast<float>(k / W - half);
        hb[0] += ex * x, hb[1] += ex * y, hb[2] += ey * x, hb[3] += ey * y, hb[4] += ex, hb[5] += ey;
      }
      for (int m = 0; m < 7; ++m) b[m] = warpSum(hb[m]);
      anchorUpdateScale(b[6], nd, ph);
    } else {
      float acc[9] = {};
      for (int k = lane; k < NW; k += 32) {
        const float d = S[k] - c, tv = T[k];
        const float ex = GX[k] * d, ey = GY[k] * d, x = static_cast<float>(k % W - half), y = static_cast<float>(k / W - half);
        acc[0] += d, acc[1] += d * d, acc[2] += d * tv;
        acc[3] += ex * x, acc[4] += ex * y, acc[5] += ey * x, acc[6] += ey * y, acc[7] += ex, acc[8] += ey;
      }
      double sums[9];
      for (int m = 0; m < 9; ++m) sums[m] = warpSum(acc[m]);
      if (!anchorPlainError(sums, nd, t_norm, st.sd + slot * 12, st.sd + slot * 12 + 6, ncc, b)) {
        result = AnchorResult::Singular;
        break;
      }
    }
    double d[6];
    solveCholesky6(L, b, d);
    if (!anchorComposeInverse(d, w)) {
      result = AnchorResult::Singular;
      break;
    }
    if (d[4] * d[4] + d[5] * d[5] < static_cast<double>(p.epsilon * p.epsilon)) break;
  }
  bool is_spent = false;
  if (result == AnchorResult::Refined && !anchorAccepted(w, q.x, q.y, ncc, p.max_shift, p.min_ncc, p.max_deformation, is_spent))
    result = AnchorResult::Rejected;
  if (lane != 0) return;
  results[i] = result;
  spent[i] = result == AnchorResult::Refined && is_spent;
  if (result != AnchorResult::Refined) return;
  points[i] = Point2f{static_cast<float>(w.tx), static_cast<float>(w.ty)};
  st.A[slot * 4] = static_cast<float>(w.a11), st.A[slot * 4 + 1] = static_cast<float>(w.a12);
  st.A[slot * 4 + 2] = static_cast<float>(w.a21), st.A[slot * 4 + 3] = static_cast<float>(w.a22);
}

template <typename T>
struct DeviceBuffer {
  T* ptr = nullptr;
  std::size_t size = 0;
  void reserve(std::size_t n) {
    if (n <= size) return;
    if (ptr) cudaFree(ptr);
    check(cudaMalloc(&ptr, n * sizeof(T)), "cudaMalloc");
    size = n;
  }
  ~DeviceBuffer() {
    if (ptr) cudaFree(ptr);
  }
};

template <typename T>
struct PinnedBuffer {
  T* ptr = nullptr;
  std::size_t size = 0;
  void reserve(std::size_t n) {
    if (n <= size) return;
    if (ptr) cudaFreeHost(ptr);
    check(cudaMallocHost(&ptr, n * sizeof(T)), "cudaMallocHost");
    size = n;
  }
  ~PinnedBuffer() {
    if (ptr) cudaFreeHost(ptr);
  }
};

dim3 grid2d(int w, int h, dim3 block) { return dim3((w + block.x - 1) / block.x, (h + block.y - 1) / block.y); }

class CudaEngine final : public TrackerEngine {
 public:
  CudaEngine() {
    // Wait for the GPU by blocking on the driver, not by spinning a CPU core. Once per
    // process, before the first engine's stream creates the context: older runtimes refuse
    // the flags on an active device (cudaErrorSetOnActiveProcess), and a refusal must not
    // linger as the runtime's last error for the next launch check to report.
    static const bool blocking_sync = [] {
      const bool ok = cudaSetDeviceFlags(cudaDeviceScheduleBlockingSync) == cudaSuccess;
      cudaGetLastError();
      return ok;
    }();
    (void)blocking_sync;
    check(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking), "cudaStreamCreate");
    check(cudaEventCreateWithFlags(&uploaded_, cudaEventDisableTiming | cudaEventBlockingSync), "cudaEventCreate");
  }
  ~CudaEngine() override {
    cudaStreamSynchronize(stream_);
    cudaEventDestroy(uploaded_);
    freeStore();
    for (auto* pyr : {&pyr_[0], &pyr_[1]})
      for (auto& l : *pyr)
        if (l.data) cudaFree(l.data);
    cudaStreamDestroy(stream_);
  }
  const char* name() const override { return "cuda"; }

  void pushImage(const ImageU8& image, int levels) override {
    cur_ ^= 1;
    auto& pyr = pyr_[cur_];
    pyr.resize(static_cast<std::size_t>(levels) + 1);
    int w = image.width, h = image.height;
    for (int l = 0; l <= levels; ++l) {
      DeviceLevel& d = pyr[static_cast<std::size_t>(l)];
      if (d.width != w || d.height != h) {
        if (d.data) cudaFree(d.data);
        d.width = w, d.height = h, d.stride = w + 2 * kB;
        check(cudaMalloc(&d.data, static_cast<std::size_t>(d.stride) * (h + 2 * kB)), "cudaMalloc level");
      }
      w = (w + 1) / 2, h = (h + 1) / 2;
    }
    // The staging buffer is reused: the previous image's copy out of it must have finished
    // (nothing obliges a caller to make a synchronising call between two images).
    check(cudaEventSynchronize(uploaded_), "previous upload");
    staging_.reserve(image.pixels.size());
    std::memcpy(staging_.ptr, image.pixels.data(), image.pixels.size());
    DeviceLevel& base = pyr[0];
    check(cudaMemcpy2DAsync(base.origin(), static_cast<std::size_t>(base.stride), staging_.ptr, static_cast<std::size_t>(image.width),
                            static_cast<std::size_t>(image.width), static_cast<std::size_t>(image.height), cudaMemcpyHostToDevice, stream_),
          "upload");
    check(cudaEventRecord(uploaded_, stream_), "upload event");
    const dim3 block(32, 8);
    for (int l = 0; l <= levels; ++l) {
      DeviceLevel& d = pyr[static_cast<std::size_t>(l)];
      if (l > 0) MCVIO_LAUNCH(pyrDownKernel, grid2d(d.width, d.height, block), block, 0, stream_)(pyr[static_cast<std::size_t>(l - 1)], d);
      MCVIO_LAUNCH(fillBorderKernel, grid2d(d.width + 2 * kB, d.height + 2 * kB, block), block, 0, stream_)(d);
    }
    check(cudaGetLastError(), "pyramid kernels");
  }

  void track(const std::vector<Point2f>& points, std::vector<Point2f>& estimates, std::vector<LkStatus>& status,
             const LkOptions& o, int levels, float fb_threshold, int fb_level) override {
    const int n = static_cast<int>(points.size());
    status.assign(points.size(), LkStatus::Tracked);
    if (n == 0) return;
    if (o.window > kMaxWindow) throw std::runtime_error("CUDA engine: LK window larger than " + std::to_string(kMaxWindow));
    const auto& prev = pyr_[cur_ ^ 1];
    const auto& curr = pyr_[cur_];
    const int top = std::min(levels, static_cast<int>(std::min(prev.size(), curr.size())) - 1);
    // Host side: initial estimates at the top level, back estimates at the backward pass's top.
    host_pts_.reserve(3 * points.size());
    Point2f* hp = host_pts_.ptr;
    const float s_top = 1.0f / static_cast<float>(1 << top);
    const int back_top = backTopLevel(top, fb_level), back_finest = backFinestLevel(top, fb_level);
    const float s_back = 1.0f / static_cast<float>(1 << back_top);
    for (int i = 0; i < n; ++i) {
      hp[i] = points[static_cast<std::size_t>(i)];
      hp[n + i] = {estimates[static_cast<std::size_t>(i)].x * s_top, estimates[static_cast<std::size_t>(i)].y * s_top};
      hp[2 * n + i] = {points[static_cast<std::size_t>(i)].x * s_back, points[static_cast<std::size_t>(i)].y * s_back};
    }
    pts_.reserve(3 * points.size());
    st_.reserve(2 * points.size());
    res_.reserve(2 * points.size());
    check(cudaMemcpyAsync(pts_.ptr, hp, 3 * points.size() * sizeof(Point2f), cudaMemcpyHostToDevice, stream_), "upload points");
    check(cudaMemsetAsync(st_.ptr, 0, 2 * points.size() * sizeof(LkStatus), stream_), "status");  // 0 = Tracked
    const LkParams p{o.window, o.max_iterations, o.epsilon, o.coarse_epsilon, o.min_eigen, o.max_residual};
    const int blocks = (n + kWarpsPerBlock - 1) / kWarpsPerBlock;
    const std::size_t shm = kWarpsPerBlock * 3 * kMaxWindow * kMaxWindow * sizeof(float);
    Point2f* d_pts = pts_.ptr;
    Point2f* d_est = pts_.ptr + n;
    Point2f* d_back = pts_.ptr + 2 * n;
    for (int l = top; l >= 0; --l)
      MCVIO_LAUNCH(lkLevelKernel, blocks, 32 * kWarpsPerBlock, shm, stream_)(prev[static_cast<std::size_t>(l)], curr[static_cast<std::size_t>(l)],
                                                                   d_pts, d_est, st_.ptr, res_.ptr, n, l, p);
    if (fb_threshold > 0)
      for (int l = back_top; l >= back_finest; --l)
        MCVIO_LAUNCH(lkLevelKernel, blocks, 32 * kWarpsPerBlock, shm, stream_)(curr[static_cast<std::size_t>(l)], prev[static_cast<std::size_t>(l)],
                                                                     d_est, d_back, st_.ptr + n, res_.ptr + n, n, l, p);
    MCVIO_LAUNCH(finishKernel, (n + 127) / 128, 128, 0, stream_)(d_pts, d_est, d_back, st_.ptr, st_.ptr + n, res_.ptr, n, curr[0].width,
                                                      curr[0].height, o.max_residual,
                                                      fb_threshold > 0 ? fb_threshold * fb_threshold : 0.f,
                                                      static_cast<float>(1 << (back_finest > 1 ? back_finest - 1 : 0)));
    check(cudaGetLastError(), "LK kernels");
    host_status_.reserve(points.size());
    check(cudaMemcpyAsync(hp + n, d_est, points.size() * sizeof(Point2f), cudaMemcpyDeviceToHost, stream_), "download");
    check(cudaMemcpyAsync(host_status_.ptr, st_.ptr, points.size() * sizeof(LkStatus), cudaMemcpyDeviceToHost, stream_), "download");
    check(cudaStreamSynchronize(stream_), "LK");
    for (int i = 0; i < n; ++i) {
      estimates[static_cast<std::size_t>(i)] = hp[n + i];
      status[static_cast<std::size_t>(i)] = host_status_.ptr[i];
    }
  }

  void detect(int level, const std::uint8_t* mask, const HarrisOptions& o, std::vector<Corner>& out) override {
    const DeviceLevel& img = pyr_[cur_][static_cast<std::size_t>(level)];
    const std::size_t n = static_cast<std::size_t>(img.width) * img.height;
    response_.reserve(n);
    counters_.reserve(2);
    corners_.reserve(kMaxCorners);
    check(cudaMemsetAsync(counters_.ptr, 0, 2 * sizeof(unsigned), stream_), "counters");
    const std::uint8_t* d_mask = nullptr;
    if (mask) {
      // The tracker's mask does not change between frames: uploaded again only for another
      // mask or another level's size (which may also have moved the buffer).
      if (mask != last_mask_ || n != last_mask_size_) {
        mask_.reserve(n);
        check(cudaMemcpyAsync(mask_.ptr, mask, n, cudaMemcpyHostToDevice, stream_), "mask");
        last_mask_ = mask;
        last_mask_size_ = n;
      }
      d_mask = mask_.ptr;
    }
    const int b = std::max(o.border, o.block_size / 2 + 1);
    const dim3 block(32, 8);
    MCVIO_LAUNCH(harrisKernel, grid2d(img.width, img.height, block), block, 0, stream_)(img, o.block_size / 2, o.k, b, response_.ptr, counters_.ptr);
    MCVIO_LAUNCH(nmsKernel, grid2d(img.width, img.height, block), block, 0, stream_)(response_.ptr, img.width, img.height, b, o.nms_radius,
                                                                           o.quality, counters_.ptr, d_mask, corners_.ptr,
                                                                           counters_.ptr + 1);
    check(cudaGetLastError(), "Harris kernels");
    host_count_.reserve(2);
    check(cudaMemcpyAsync(host_count_.ptr, counters_.ptr, 2 * sizeof(unsigned), cudaMemcpyDeviceToHost, stream_), "count");
    check(cudaStreamSynchronize(stream_), "Harris");
    const unsigned count = std::min<unsigned>(host_count_.ptr[1], kMaxCorners);
    host_corners_.reserve(kMaxCorners);
    if (count > 0) {
      check(cudaMemcpyAsync(host_corners_.ptr, corners_.ptr, count * sizeof(Corner), cudaMemcpyDeviceToHost, stream_), "corners");
      check(cudaStreamSynchronize(stream_), "corners");
    }
    out.assign(host_corners_.ptr, host_corners_.ptr + count);
    // Atomic compaction scrambles the order: restore the CPU's scan order.
    std::sort(out.begin(), out.end(), [](const Corner& p, const Corner& q) { return p.y != q.y ? p.y < q.y : p.x < q.x; });
  }

  void setAnchorOptions(const AnchorOptions& o) override {
    if (o.window > kMaxWindow || o.window < 3 || o.window % 2 == 0)
      throw std::runtime_error("CUDA engine: the anchor window must be odd, 3 to " + std::to_string(kMaxWindow) + " px");
    anchor_ = AnchorParams{o.window, o.max_iterations, o.epsilon, o.max_shift_px, o.min_ncc, o.min_eigen, o.max_deformation,
                           o.huber_scale};
  }

  void makeAnchors(const std::vector<int>& slots, const std::vector<Point2f>& points, std::vector<std::uint8_t>& valid) override {
    const int n = static_cast<int>(slots.size());
    valid.assign(slots.size(), 0);
    if (n == 0) return;
    reserveSlots(*std::max_element(slots.begin(), slots.end()) + 1);
    uploadAnchorJobs(slots, points);
    const int blocks = (n + kWarpsPerBlock - 1) / kWarpsPerBlock;
    MCVIO_LAUNCH(makeAnchorKernel, blocks, 32 * kWarpsPerBlock, 0, stream_)(pyr_[cur_][0], job_slots_.ptr, job_pts_.ptr, n, anchor_, store_,
                                                                  job_flags_.ptr);
    check(cudaGetLastError(), "anchor kernel");
    host_flags_.reserve(slots.size());
    check(cudaMemcpyAsync(host_flags_.ptr, job_flags_.ptr, slots.size(), cudaMemcpyDeviceToHost, stream_), "download");
    check(cudaStreamSynchronize(stream_), "anchors");
    valid.assign(host_flags_.ptr, host_flags_.ptr + n);
  }

  void refineAnchors(const std::vector<int>& slots, std::vector<Point2f>& points, std::vector<AnchorResult>& results,
                     std::vector<std::uint8_t>& spent) override {
    const int n = static_cast<int>(slots.size());
    results.assign(slots.size(), AnchorResult::Singular);
    spent.assign(slots.size(), 0);
    if (n == 0) return;
    if (*std::max_element(slots.begin(), slots.end()) >= slot_capacity_) throw std::runtime_error("CUDA engine: anchor slot never made");
    uploadAnchorJobs(slots, points);
    job_results_.reserve(slots.size());
    const int blocks = (n + kWarpsPerBlock - 1) / kWarpsPerBlock;
    const std::size_t shm = kWarpsPerBlock * kMaxWindow * kMaxWindow * sizeof(float);
    MCVIO_LAUNCH(refineAnchorKernel, blocks, 32 * kWarpsPerBlock, shm, stream_)(pyr_[cur_][0], job_slots_.ptr, job_pts_.ptr, n, anchor_, store_,
                                                                      job_results_.ptr, job_flags_.ptr);
    check(cudaGetLastError(), "anchor kernel");
    host_flags_.reserve(slots.size());
    host_results_.reserve(slots.size());
    check(cudaMemcpyAsync(host_pts_.ptr, job_pts_.ptr, slots.size() * sizeof(Point2f), cudaMemcpyDeviceToHost, stream_), "download");
    check(cudaMemcpyAsync(host_results_.ptr, job_results_.ptr, slots.size() * sizeof(AnchorResult), cudaMemcpyDeviceToHost, stream_),
          "download");
    check(cudaMemcpyAsync(host_flags_.ptr, job_flags_.ptr, slots.size(), cudaMemcpyDeviceToHost, stream_), "download");
    check(cudaStreamSynchronize(stream_), "anchors");
    for (int k = 0; k < n; ++k) {
      results[static_cast<std::size_t>(k)] = host_results_.ptr[k];
      if (host_results_.ptr[k] == AnchorResult::Refined) {
        points[static_cast<std::size_t>(k)] = host_pts_.ptr[k];
        spent[static_cast<std::size_t>(k)] = host_flags_.ptr[k];
      }
    }
  }

 private:
  // Slots and points of one anchor call, up through pinned memory.
  void uploadAnchorJobs(const std::vector<int>& slots, const std::vector<Point2f>& points) {
    const std::size_t n = slots.size();
    host_slots_.reserve(n);
    host_pts_.reserve(3 * n);
    std::copy(slots.begin(), slots.end(), host_slots_.ptr);
    std::copy(points.begin(), points.begin() + static_cast<std::ptrdiff_t>(n), host_pts_.ptr);
    job_slots_.reserve(n);
    job_pts_.reserve(n);
    job_flags_.reserve(n);
    check(cudaMemcpyAsync(job_slots_.ptr, host_slots_.ptr, n * sizeof(int), cudaMemcpyHostToDevice, stream_), "upload slots");
    check(cudaMemcpyAsync(job_pts_.ptr, host_pts_.ptr, n * sizeof(Point2f), cudaMemcpyHostToDevice, stream_), "upload points");
  }

  // Grows the anchor store to `needed` slots, keeping the anchors it holds.
  void reserveSlots(int needed) {
    if (needed <= slot_capacity_) return;
    const int cap = std::max(needed, 2 * slot_capacity_);
    const int stride = kMaxWindow * kMaxWindow;
    AnchorStore next;
    next.stride = stride;
    auto grow = [&](auto*& dst, auto* src, std::size_t per_slot) {
      using T = std::remove_pointer_t<std::remove_reference_t<decltype(dst)>>;
      check(cudaMalloc(&dst, static_cast<std::size_t>(cap) * per_slot * sizeof(T)), "cudaMalloc anchors");
      if (src) {
        check(cudaMemcpyAsync(dst, src, static_cast<std::size_t>(slot_capacity_) * per_slot * sizeof(T), cudaMemcpyDeviceToDevice, stream_),
              "copy anchors");
      }
    };
    grow(next.t, store_.t, stride);
    grow(next.gx, store_.gx, stride);
    grow(next.gy, store_.gy, stride);
    grow(next.A, store_.A, 4);
    grow(next.t_norm, store_.t_norm, 1);
    grow(next.L, store_.L, 36);
    grow(next.sd, store_.sd, 12);
    check(cudaStreamSynchronize(stream_), "copy anchors");
    freeStore();
    store_ = next;
    slot_capacity_ = cap;
  }

  void freeStore() {
    for (void* p : {static_cast<void*>(store_.t), static_cast<void*>(store_.gx), static_cast<void*>(store_.gy), static_cast<void*>(store_.A),
                    static_cast<void*>(store_.t_norm), static_cast<void*>(store_.L), static_cast<void*>(store_.sd)})
      if (p) cudaFree(p);
    store_ = AnchorStore{};
  }

  AnchorParams anchor_{21, 8, 0.01f, 1.5f, 0.5f, 1.0f, 0.5f, 2.0f};
  AnchorStore store_;
  int slot_capacity_ = 0;
  PinnedBuffer<int> host_slots_;
  PinnedBuffer<std::uint8_t> host_flags_;
  PinnedBuffer<AnchorResult> host_results_;
  DeviceBuffer<int> job_slots_;
  DeviceBuffer<Point2f> job_pts_;
  DeviceBuffer<std::uint8_t> job_flags_;
  DeviceBuffer<AnchorResult> job_results_;
  cudaStream_t stream_{};
  cudaEvent_t uploaded_{};  // recorded after each image's copy out of staging_
  std::vector<DeviceLevel> pyr_[2];
  int cur_ = 0;
  PinnedBuffer<std::uint8_t> staging_;
  PinnedBuffer<Point2f> host_pts_;
  PinnedBuffer<LkStatus> host_status_;
  PinnedBuffer<unsigned> host_count_;
  PinnedBuffer<Corner> host_corners_;
  DeviceBuffer<Point2f> pts_;
  DeviceBuffer<LkStatus> st_;
  DeviceBuffer<float> res_, response_;
  DeviceBuffer<unsigned> counters_;
  DeviceBuffer<Corner> corners_;
  DeviceBuffer<std::uint8_t> mask_;
  const std::uint8_t* last_mask_ = nullptr;
  std::size_t last_mask_size_ = 0;
};

}  // namespace

bool cudaEngineAvailable(std::string* reason) {
  int n = 0;
  const cudaError_t e = cudaGetDeviceCount(&n);
  if (e != cudaSuccess || n == 0) {
    if (reason) *reason = e != cudaSuccess ? std::string("no usable CUDA device (") + cudaGetErrorString(e) + ")" : "no CUDA device";
    return false;
  }
  return true;
}

std::unique_ptr<TrackerEngine> makeCudaEngine() {
  std::string why;
  if (!cudaEngineAvailable(&why)) throw std::runtime_error(why);
  return std::make_unique<CudaEngine>();
}

}  // namespace mcvio::fe
