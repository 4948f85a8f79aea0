// The CUDA engine: image pyramid, Harris response + non-maximum suppression + compaction,
// pyramidal LK with the forward-backward check, and the anchored refinement, all on one
// stream per engine (one per camera, so cameras overlap). The previous pyramid stays on the
// device; images go up from pinned memory; only point lists and corner lists come back. The
// per-pixel and per-point arithmetic is the CPU path's (kernels.hpp), so both compute the same
// numbers. Each runtime call costs the host a few microseconds of #5's 0.1 ms a frame, so a
// frame makes few: the pyramid (upload and a kernel a level) as one CUDA graph, one launch
// for all of LK (every level, both directions, the final checks), two for Harris, one for the
// refinement, and one copy each way per call (16 calls a frame in all, 20 without the graph,
// counted by the CPU emulator's tests).
#include <cuda_runtime.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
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

// 5x5 binomial decimation; integer arithmetic identical to the CPU path (bit-exact). The
// grid covers the border too: a border pixel takes the value of the nearest pixel inside,
// computed again, which is what fillBorderKernel would copy there — one launch a level.
__global__ void pyrDownKernel(DeviceLevel src, DeviceLevel dst) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x - kB, y = blockIdx.y * blockDim.y + threadIdx.y - kB;
  if (x >= dst.width + kB || y >= dst.height + kB) return;
  const int cx = min(max(x, 0), dst.width - 1), cy = min(max(y, 0), dst.height - 1);
  const std::uint8_t* s = src.origin();
  int rows[5];
  for (int k = 0; k < 5; ++k) {
    const int sy = min(2 * cy + k - 2, src.height + 1);
    const std::uint8_t* r = s + sy * src.stride + 2 * cx - 2;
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

// One pyramid level of LK for one point, by one warp (every lane computes the same scalars
// from the warp's sums, so all take the same branches). `point` is the level-0 pixel whose
// patch in `prev` is tracked; `q` is the estimate in this level's coordinates on entry and
// is left in the next finer level's (or, at level 0, level 0's).
__device__ LkStatus lkLevel(const DeviceLevel& prev, const DeviceLevel& next, Point2f point, Point2f& q, float& residual,
                            int level, const LkParams& p, float* T, float* GX, float* GY, int lane) {
  const int W = p.window, half = W / 2, NW = W * W;
  const float scale = 1.0f / static_cast<float>(1 << level);
  const float px = point.x * scale, py = point.y * scale;
  if (!fits(prev, px, py, half)) return LkStatus::LeftImage;
  DeviceLevel pv = prev, nx = next;  // origin() is not const
  // Template and gradients (central differences of the same bilinear samples as the CPU).
  const BilinearWeights wt = bilinearWeights(px - half - 1, py - half - 1);
  float a = 0, b = 0, c = 0;
  __syncwarp();  // the previous level's reads of T, GX, GY are done
  for (int k = lane; k < NW; k += 32) {
    const int ii = k % W, jj = k / W;
    const float t = sampleBilinear(pv.origin(), pv.stride, wt, ii + 1, jj + 1);
    const float gx = 0.5f * (sampleBilinear(pv.origin(), pv.stride, wt, ii + 2, jj + 1) -
                             sampleBilinear(pv.origin(), pv.stride, wt, ii, jj + 1));
    const float gy = 0.5f * (sampleBilinear(pv.origin(), pv.stride, wt, ii + 1, jj + 2) -
                             sampleBilinear(pv.origin(), pv.stride, wt, ii + 1, jj));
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
      const float d = sampleBilinear(nx.origin(), nx.stride, w, k % W, k / W) - t_mean;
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
  if (level > 0) q = Point2f{2.0f * q.x, 2.0f * q.y};
  residual = mean_abs;
  return s;
}

// A pyramid's levels by value, for a kernel's parameters.
constexpr int kMaxLevels = 9;  // the config allows pyramid_levels up to 8
struct PyramidView {
  DeviceLevel level[kMaxLevels];
};

struct TrackParams {
  int n, top, back_top, back_finest, width, height;
  float max_residual, fb2, back_scale;  // fb2 = 0: no forward-backward check
};

// The whole of track() for every point, one warp per point, in one launch: LK down the
// pyramid from the prediction, the final checks at level 0 (inside the image, residual), and
// the forward-backward test — the tracked point taken back from the original point on the
// backward levels; `back_scale` takes that result to level 0. Input: n points, then their n
// predictions (level 0); output: n results and n statuses.
__global__ void lkTrackKernel(PyramidView prev, PyramidView curr, const Point2f* in, Point2f* out, LkStatus* status,
                              TrackParams t, LkParams p) {
  MCVIO_DYNAMIC_SHARED(float, shm);
  const int warp = threadIdx.x / 32, lane = threadIdx.x % 32;
  const int i = blockIdx.x * kWarpsPerBlock + warp;
  if (i >= t.n) return;
  float* T = shm + warp * 3 * kMaxWindow * kMaxWindow;
  float* GX = T + kMaxWindow * kMaxWindow;
  float* GY = GX + kMaxWindow * kMaxWindow;
  const Point2f point = in[i], predicted = in[t.n + i];
  const float s_top = 1.0f / static_cast<float>(1 << t.top);
  Point2f q{predicted.x * s_top, predicted.y * s_top};
  float residual = 0;
  LkStatus s = LkStatus::Tracked;
  for (int l = t.top; l >= 0 && s == LkStatus::Tracked; --l)
    s = lkLevel(prev.level[l], curr.level[l], point, q, residual, l, p, T, GX, GY, lane);
  if (s == LkStatus::Tracked && (q.x < 0 || q.y < 0 || q.x > t.width - 1 || q.y > t.height - 1)) s = LkStatus::LeftImage;
  if (s == LkStatus::Tracked && residual > t.max_residual) s = LkStatus::Diverged;
  if (s == LkStatus::Tracked && t.fb2 > 0) {
    const float s_back = 1.0f / static_cast<float>(1 << t.back_top);
    Point2f back{point.x * s_back, point.y * s_back};
    float back_residual = 0;
    LkStatus sb = LkStatus::Tracked;
    for (int l = t.back_top; l >= t.back_finest && sb == LkStatus::Tracked; --l)
      sb = lkLevel(curr.level[l], prev.level[l], q, back, back_residual, l, p, T, GX, GY, lane);
    const float dx = t.back_scale * back.x - point.x, dy = t.back_scale * back.y - point.y;
    if (sb != LkStatus::Tracked || dx * dx + dy * dy > t.fb2) s = LkStatus::Diverged;
  }
  if (lane == 0) {
    out[i] = q;
    status[i] = s;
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
    const char* graphs = std::getenv("MCVIO_CUDA_GRAPHS");
    graphs_on_ = !(graphs && std::string(graphs) == "0");
    check(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking), "cudaStreamCreate");
    check(cudaEventCreateWithFlags(&uploaded_, cudaEventDisableTiming | cudaEventBlockingSync), "cudaEventCreate");
  }
  ~CudaEngine() override {
    cudaStreamSynchronize(stream_);
    cudaEventDestroy(uploaded_);
    for (auto& g : graphs_)
      if (g.exec) cudaGraphExecDestroy(g.exec);
    freeStore();
    for (auto* pyr : {&pyr_[0], &pyr_[1]})
      for (auto& l : *pyr)
        if (l.data) cudaFree(l.data);
    cudaStreamDestroy(stream_);
  }
  const char* name() const override { return "cuda"; }

  void pushImage(const ImageU8& image, int levels) override {
    // Kernels take a pyramid by value (PyramidView), and its graph's key holds every level.
    if (levels < 0 || levels + 1 > kMaxLevels)
      throw std::runtime_error("CUDA engine: " + std::to_string(levels) + " pyramid levels (0 to " + std::to_string(kMaxLevels - 1) + ")");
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
    if (!graphs_on_ || !launchPyramidGraph(image.width, image.height)) enqueuePyramid(pyr, image.width, image.height);
    check(cudaEventRecord(uploaded_, stream_), "upload event");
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
    const int back_top = backTopLevel(top, fb_level), back_finest = backFinestLevel(top, fb_level);
    // One buffer each way: up the points and their predictions, back the results and their
    // statuses (contiguous, so one copy each way).
    const std::size_t un = points.size(), up = 2 * un * sizeof(Point2f), down = un * (sizeof(Point2f) + sizeof(LkStatus));
    lk_host_.reserve(up + down);
    lk_dev_.reserve(up + down);
    auto* hp = reinterpret_cast<Point2f*>(lk_host_.ptr);
    std::copy(points.begin(), points.end(), hp);
    std::copy(estimates.begin(), estimates.end(), hp + un);
    check(cudaMemcpyAsync(lk_dev_.ptr, lk_host_.ptr, up, cudaMemcpyHostToDevice, stream_), "upload points");
    PyramidView pv, cv;
    for (int l = 0; l <= top; ++l) pv.level[l] = prev[static_cast<std::size_t>(l)], cv.level[l] = curr[static_cast<std::size_t>(l)];
    const LkParams p{o.window, o.max_iterations, o.epsilon, o.coarse_epsilon, o.min_eigen, o.max_residual};
    const TrackParams tp{n, top, back_top, back_finest, curr[0].width, curr[0].height, o.max_residual,
                         fb_threshold > 0 ? fb_threshold * fb_threshold : 0.f,
                         static_cast<float>(1 << (back_finest > 1 ? back_finest - 1 : 0))};
    const int blocks = (n + kWarpsPerBlock - 1) / kWarpsPerBlock;
    const std::size_t shm = kWarpsPerBlock * 3 * kMaxWindow * kMaxWindow * sizeof(float);
    auto* d_in = reinterpret_cast<const Point2f*>(lk_dev_.ptr);
    auto* d_out = reinterpret_cast<Point2f*>(lk_dev_.ptr + up);
    auto* d_status = reinterpret_cast<LkStatus*>(lk_dev_.ptr + up + un * sizeof(Point2f));
    MCVIO_LAUNCH(lkTrackKernel, blocks, 32 * kWarpsPerBlock, shm, stream_)(pv, cv, d_in, d_out, d_status, tp, p);
    check(cudaGetLastError(), "LK kernel");
    check(cudaMemcpyAsync(lk_host_.ptr + up, lk_dev_.ptr + up, down, cudaMemcpyDeviceToHost, stream_), "download");
    check(cudaStreamSynchronize(stream_), "LK");
    const auto* results = reinterpret_cast<const Point2f*>(lk_host_.ptr + up);
    const auto* statuses = reinterpret_cast<const LkStatus*>(lk_host_.ptr + up + un * sizeof(Point2f));
    std::copy(results, results + un, estimates.begin());
    std::copy(statuses, statuses + un, status.begin());
  }

  void detect(int level, const std::uint8_t* mask, const HarrisOptions& o, std::vector<Corner>& out) override {
    const DeviceLevel& img = pyr_[cur_][static_cast<std::size_t>(level)];
    const std::size_t n = static_cast<std::size_t>(img.width) * img.height;
    response_.reserve(n);
    // The two counters (maximum response, corners) and the corner list in one buffer, so that
    // one copy brings back the count and, mostly, all the corners.
    constexpr std::size_t kListAt = 2 * sizeof(unsigned);
    detected_.reserve(kListAt + kMaxCorners * sizeof(Corner));
    host_detected_.reserve(kListAt + kMaxCorners * sizeof(Corner));
    auto* counters = reinterpret_cast<unsigned*>(detected_.ptr);
    auto* corners = reinterpret_cast<Corner*>(detected_.ptr + kListAt);
    check(cudaMemsetAsync(counters, 0, kListAt, stream_), "counters");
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
    MCVIO_LAUNCH(harrisKernel, grid2d(img.width, img.height, block), block, 0, stream_)(img, o.block_size / 2, o.k, b, response_.ptr, counters);
    MCVIO_LAUNCH(nmsKernel, grid2d(img.width, img.height, block), block, 0, stream_)(response_.ptr, img.width, img.height, b, o.nms_radius,
                                                                           o.quality, counters, d_mask, corners, counters + 1);
    check(cudaGetLastError(), "Harris kernels");
    // As many corners as the last detection found, and room to spare; the rest, if more came.
    const std::size_t expected = std::min<std::size_t>(kMaxCorners, 2 * expected_corners_ + 256);
    check(cudaMemcpyAsync(host_detected_.ptr, detected_.ptr, kListAt + expected * sizeof(Corner), cudaMemcpyDeviceToHost, stream_),
          "corners");
    check(cudaStreamSynchronize(stream_), "Harris");
    const unsigned count = std::min<unsigned>(reinterpret_cast<const unsigned*>(host_detected_.ptr)[1], kMaxCorners);
    if (count > expected) {
      const std::size_t from = kListAt + expected * sizeof(Corner);
      check(cudaMemcpyAsync(host_detected_.ptr + from, detected_.ptr + from, (count - expected) * sizeof(Corner),
                            cudaMemcpyDeviceToHost, stream_),
            "corners");
      check(cudaStreamSynchronize(stream_), "corners");
    }
    expected_corners_ = count;
    const auto* list = reinterpret_cast<const Corner*>(host_detected_.ptr + kListAt);
    out.assign(list, list + count);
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
    const JobLayout j = uploadAnchorJobs(slots, points);
    const int blocks = (n + kWarpsPerBlock - 1) / kWarpsPerBlock;
    MCVIO_LAUNCH(makeAnchorKernel, blocks, 32 * kWarpsPerBlock, 0, stream_)(
        pyr_[cur_][0], reinterpret_cast<const int*>(job_dev_.ptr), reinterpret_cast<const Point2f*>(job_dev_.ptr + j.points), n,
        anchor_, store_, job_dev_.ptr + j.flags);
    check(cudaGetLastError(), "anchor kernel");
    check(cudaMemcpyAsync(job_host_.ptr + j.flags, job_dev_.ptr + j.flags, slots.size(), cudaMemcpyDeviceToHost, stream_), "download");
    check(cudaStreamSynchronize(stream_), "anchors");
    valid.assign(job_host_.ptr + j.flags, job_host_.ptr + j.flags + n);
  }

  void refineAnchors(const std::vector<int>& slots, std::vector<Point2f>& points, std::vector<AnchorResult>& results,
                     std::vector<std::uint8_t>& spent) override {
    const int n = static_cast<int>(slots.size());
    results.assign(slots.size(), AnchorResult::Singular);
    spent.assign(slots.size(), 0);
    if (n == 0) return;
    if (*std::max_element(slots.begin(), slots.end()) >= slot_capacity_) throw std::runtime_error("CUDA engine: anchor slot never made");
    const JobLayout j = uploadAnchorJobs(slots, points);
    const int blocks = (n + kWarpsPerBlock - 1) / kWarpsPerBlock;
    const std::size_t shm = kWarpsPerBlock * kMaxWindow * kMaxWindow * sizeof(float);
    MCVIO_LAUNCH(refineAnchorKernel, blocks, 32 * kWarpsPerBlock, shm, stream_)(
        pyr_[cur_][0], reinterpret_cast<const int*>(job_dev_.ptr), reinterpret_cast<Point2f*>(job_dev_.ptr + j.points), n, anchor_,
        store_, reinterpret_cast<AnchorResult*>(job_dev_.ptr + j.results), job_dev_.ptr + j.flags);
    check(cudaGetLastError(), "anchor kernel");
    // Points, verdicts and flags lie end to end: one copy back.
    check(cudaMemcpyAsync(job_host_.ptr + j.points, job_dev_.ptr + j.points, j.total - j.points, cudaMemcpyDeviceToHost, stream_),
          "download");
    check(cudaStreamSynchronize(stream_), "anchors");
    const auto* refined = reinterpret_cast<const Point2f*>(job_host_.ptr + j.points);
    const auto* verdicts = reinterpret_cast<const AnchorResult*>(job_host_.ptr + j.results);
    const std::uint8_t* flags = job_host_.ptr + j.flags;
    for (int k = 0; k < n; ++k) {
      results[static_cast<std::size_t>(k)] = verdicts[k];
      if (verdicts[k] == AnchorResult::Refined) {
        points[static_cast<std::size_t>(k)] = refined[k];
        spent[static_cast<std::size_t>(k)] = flags[k];
      }
    }
  }

 private:
  // The pyramid's work on the stream: the upload out of the staging buffer, the base level's
  // border, a decimation (border included) a level.
  void enqueuePyramid(std::vector<DeviceLevel>& pyr, int width, int height) {
    DeviceLevel& base = pyr[0];
    check(cudaMemcpy2DAsync(base.origin(), static_cast<std::size_t>(base.stride), staging_.ptr, static_cast<std::size_t>(width),
                            static_cast<std::size_t>(width), static_cast<std::size_t>(height), cudaMemcpyHostToDevice, stream_),
          "upload");
    const dim3 block(32, 8);
    for (std::size_t l = 0; l < pyr.size(); ++l) {
      DeviceLevel& d = pyr[l];
      const dim3 grid = grid2d(d.width + 2 * kB, d.height + 2 * kB, block);
      if (l == 0)
        MCVIO_LAUNCH(fillBorderKernel, grid, block, 0, stream_)(d);
      else
        MCVIO_LAUNCH(pyrDownKernel, grid, block, 0, stream_)(pyr[l - 1], d);
    }
    check(cudaGetLastError(), "pyramid kernels");
  }

  // The same work as one CUDA graph launch instead of a copy and a launch a level: a graph per
  // pyramid buffer, captured again when the buffers it names change (another image size).
  // False, with the graphs off for this engine and a one-line message, where the runtime
  // cannot capture or instantiate it; the caller then enqueues the work itself.
  bool launchPyramidGraph(int width, int height) {
    auto& pyr = pyr_[cur_];
    PyramidGraph& g = graphs_[cur_];
    PyramidGraph::Key key{reinterpret_cast<std::uintptr_t>(staging_.ptr), static_cast<std::uintptr_t>(width),
                          static_cast<std::uintptr_t>(height)};
    for (std::size_t l = 0; l < pyr.size(); ++l) key[3 + l] = reinterpret_cast<std::uintptr_t>(pyr[l].data);
    if (!g.exec || g.key != key) {
      if (g.exec) cudaGraphExecDestroy(g.exec);
      g.exec = nullptr;
      // Thread-local: the other cameras' engines may allocate on their threads meanwhile.
      if (cudaStreamBeginCapture(stream_, cudaStreamCaptureModeThreadLocal) != cudaSuccess) return graphsOff("capture");
      cudaGraph_t graph = nullptr;
      try {
        enqueuePyramid(pyr, width, height);
      } catch (const std::exception&) {
        cudaStreamEndCapture(stream_, &graph);
        if (graph) cudaGraphDestroy(graph);
        return graphsOff("the pyramid's capture");
      }
      if (cudaStreamEndCapture(stream_, &graph) != cudaSuccess || !graph) return graphsOff("the end of the capture");
      const cudaError_t e = cudaGraphInstantiate(&g.exec, graph, 0);
      cudaGraphDestroy(graph);
      if (e != cudaSuccess) {
        g.exec = nullptr;
        return graphsOff("instantiation");
      }
      g.key = key;
    }
    check(cudaGraphLaunch(g.exec, stream_), "pyramid graph");
    return true;
  }

  bool graphsOff(const char* where) {
    const cudaError_t e = cudaGetLastError();  // no stale error for the next check
    graphs_on_ = false;
    static std::atomic<bool> said{false};
    if (!said.exchange(true))
      std::fprintf(stderr, "mcvio: CUDA graphs unavailable (%s failed: %s); the pyramid's kernels are launched one by one\n", where,
                   cudaGetErrorString(e));
    return false;
  }

  // One anchor call's buffer, the same on both sides: the slots (padded to 8 bytes), the
  // points (refined in place), the verdicts and the flags (validity or spent), end to end.
  struct JobLayout {
    std::size_t points, results, flags, total;
  };
  static JobLayout jobLayout(std::size_t n) {
    JobLayout j;
    j.points = (n * sizeof(int) + 7) / 8 * 8;
    j.results = j.points + n * sizeof(Point2f);
    j.flags = j.results + n * sizeof(AnchorResult);
    j.total = j.flags + n;
    return j;
  }

  // Slots and points of one anchor call, up through pinned memory in one copy.
  JobLayout uploadAnchorJobs(const std::vector<int>& slots, const std::vector<Point2f>& points) {
    const std::size_t n = slots.size();
    const JobLayout j = jobLayout(n);
    job_host_.reserve(j.total);
    job_dev_.reserve(j.total);
    std::copy(slots.begin(), slots.end(), reinterpret_cast<int*>(job_host_.ptr));
    std::copy(points.begin(), points.begin() + static_cast<std::ptrdiff_t>(n), reinterpret_cast<Point2f*>(job_host_.ptr + j.points));
    check(cudaMemcpyAsync(job_dev_.ptr, job_host_.ptr, j.results, cudaMemcpyHostToDevice, stream_), "upload anchor jobs");
    return j;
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
  PinnedBuffer<std::uint8_t> job_host_;  // anchor calls (jobLayout)
  DeviceBuffer<std::uint8_t> job_dev_;
  cudaStream_t stream_{};
  cudaEvent_t uploaded_{};  // recorded after each image's pyramid work (its copy out of staging_ first)
  std::vector<DeviceLevel> pyr_[2];
  struct PyramidGraph {
    // The staging buffer, the image size, the levels' buffers (unused levels 0): checked
    // every frame, so a fixed array rather than a vector to build.
    using Key = std::array<std::uintptr_t, 3 + kMaxLevels>;
    cudaGraphExec_t exec = nullptr;
    Key key{};
  };
  PyramidGraph graphs_[2];  // one per pyramid buffer
  bool graphs_on_ = true;   // MCVIO_CUDA_GRAPHS=0 turns them off (to measure what they save)
  int cur_ = 0;
  PinnedBuffer<std::uint8_t> staging_;
  PinnedBuffer<std::uint8_t> lk_host_;  // track(): points and predictions up, results and statuses back
  DeviceBuffer<std::uint8_t> lk_dev_;
  PinnedBuffer<std::uint8_t> host_detected_;  // detect(): the counters, then the corners
  DeviceBuffer<float> response_;
  DeviceBuffer<std::uint8_t> detected_;
  std::size_t expected_corners_ = 0;  // the last detection's count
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
