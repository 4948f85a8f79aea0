#pragma once
// Per-pixel and per-feature arithmetic of the front-end, written once for the CPU path and
// the CUDA kernels (`MCVIO_HD` = __host__ __device__ under nvcc). Plain C++17: no Eigen, no
// OpenCV, no standard containers, so that nvcc and any host compiler accept it.
#include <cmath>
#include <cstdint>

#if defined(__CUDACC__)
#define MCVIO_HD __host__ __device__ __forceinline__
#else
#define MCVIO_HD inline
#endif

namespace mcvio::fe {

/// Sobel derivatives at (x, y) of a row-major 8-bit image (caller keeps 1 px from borders).
/// Returns the unnormalised Sobel sums (8 x the derivative), as OpenCV's cornerHarris uses.
MCVIO_HD void sobel(const std::uint8_t* img, int stride, int x, int y, float& gx, float& gy) {
  const std::uint8_t* r0 = img + (y - 1) * stride + x;
  const std::uint8_t* r1 = r0 + stride;
  const std::uint8_t* r2 = r1 + stride;
  gx = static_cast<float>((r0[1] - r0[-1]) + 2 * (r1[1] - r1[-1]) + (r2[1] - r2[-1]));
  gy = static_cast<float>((r2[-1] - r0[-1]) + 2 * (r2[0] - r0[0]) + (r2[1] - r0[1]));
}

/// Harris response det(M) - k trace(M)^2 of the structure tensor sums (a = sum gx^2,
/// b = sum gx gy, c = sum gy^2).
MCVIO_HD float harrisResponse(float a, float b, float c, float k) {
  const float det = a * c - b * b;
  const float tr = a + c;
  return det - k * tr * tr;
}

/// Bilinear weights of a sub-pixel position, as used by every patch sample of a window whose
/// offsets are whole pixels (so one set of weights serves the whole window).
struct BilinearWeights {
  int x0, y0;
  float w00, w01, w10, w11;
};

MCVIO_HD BilinearWeights bilinearWeights(float x, float y) {
  const float flx = floorf(x), fly = floorf(y);
  const float fx = x - flx, fy = y - fly;
  BilinearWeights w;
  w.x0 = static_cast<int>(flx);
  w.y0 = static_cast<int>(fly);
  w.w00 = (1 - fx) * (1 - fy);
  w.w01 = fx * (1 - fy);
  w.w10 = (1 - fx) * fy;
  w.w11 = fx * fy;
  return w;
}

/// Bilinear sample at (w.x0 + dx, w.y0 + dy) + the fractional part held in w.
MCVIO_HD float sampleBilinear(const std::uint8_t* img, int stride, const BilinearWeights& w, int dx, int dy) {
  const std::uint8_t* p = img + (w.y0 + dy) * stride + (w.x0 + dx);
  return w.w00 * p[0] + w.w01 * p[1] + w.w10 * p[stride] + w.w11 * p[stride + 1];
}

/// Solves the 2x2 LK normal equations [a b; b c] d = [ex; ey]; false if the window has no
/// texture in some direction (smallest eigenvalue per pixel below `min_eig`).
MCVIO_HD bool solveLk(float a, float b, float c, float ex, float ey, float n_pixels, float min_eig, float& dx, float& dy) {
  const float det = a * c - b * b;
  // Smallest eigenvalue of the normalised tensor, as OpenCV's minEigThreshold.
  const float half_tr = 0.5f * (a + c);
  const float disc = 0.25f * (a - c) * (a - c) + b * b;
  float root = disc > 0 ? disc : 0.0f;
  root = sqrtf(root);
  const float min_eigen = (half_tr - root) / n_pixels;
  if (!(min_eigen >= min_eig) || det == 0.0f) return false;
  const float inv = 1.0f / det;
  dx = (c * ex - b * ey) * inv;
  dy = (a * ey - b * ex) * inv;
  return true;
}

/// LK with an offset between the frames: the residual is e = (v - m_v) - (t - m_t), v the new
/// image's samples, t the template's, m their means over the window (zero-mean SSD). Without
/// it, a brightness change across the window (vignetting as the patch moves, exposure) is
/// partly explained by a shift, against the flow. A gain as well, whether the spreads' ratio or
/// estimated jointly with the shift, made pure sub-pixel shifts worse (0.05 -> 0.07 px: their
/// bilinear samples are smoothed by their phase, which a gain absorbs), and the spreads' ratio
/// gained nothing on the simulated helmet: left out.
struct LkPhotometry {
  float gx_sum = 0, gy_sum = 0;  ///< sum of the template's gradients
  float gx_t = 0, gy_t = 0;      ///< sum of gradient times (t - m_t)
};

/// The new samples' mean offset `md` (of d = v - m_t) and the gradient-weighted residual
/// (ex, ey) from one pass's sums over the window of n pixels: sum d, sum gx d, sum gy d.
MCVIO_HD void lkOffsetError(const LkPhotometry& t, float n, float sd, float sgx_d, float sgy_d, float& ex, float& ey,
                            float& md) {
  md = sd / n;
  ex = sgx_d - md * t.gx_sum - t.gx_t;
  ey = sgy_d - md * t.gy_sum - t.gy_t;
}

/// Whether an LK update (dx, dy) at pyramid `level` is short enough to stop: `epsilon` at
/// level 0, `coarse_epsilon` above it (the next level refines the point anyway).
MCVIO_HD bool lkConverged(float dx, float dy, int level, float epsilon, float coarse_epsilon) {
  const float eps = level > 0 ? coarse_epsilon : epsilon;
  return dx * dx + dy * dy < eps * eps;
}

/// 5-tap binomial [1 4 6 4 1] / 16 weights of the pyramid's 2x decimation.
MCVIO_HD int binomial5(int a, int b, int c, int d, int e) { return a + 4 * b + 6 * c + 4 * d + e; }

}  // namespace mcvio::fe
