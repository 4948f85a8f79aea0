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

// ---- The anchored refinement's per-track arithmetic (anchor_refine.hpp) -------------------
// The sums over the window are the engines' business (SIMD lanes on the CPU, a warp on the
// GPU); what they are turned into — gain, offset, Huber threshold, the warp update and the
// verdict — is written once here. Double precision: the sums are over ~450 samples.

/// The affine warp x -> (tx, ty) + [a11 a12; a21 a22] x of the window offsets x.
struct AffineWarp {
  double a11 = 1, a12 = 0, a21 = 0, a22 = 1, tx = 0, ty = 0;
};

/// Whether the warp of the window [-r, r]^2 stays where bilinear samples exist, with
/// `rows_below` image rows below every sample's top-left pixel (1: its bilinear neighbour).
MCVIO_HD bool warpInside(int width, int height, float tx, float ty, const float A[4], float r, int rows_below) {
  for (int sy = -1; sy <= 1; sy += 2)
    for (int sx = -1; sx <= 1; sx += 2) {
      const float u = tx + A[0] * r * sx + A[1] * r * sy, v = ty + A[2] * r * sx + A[3] * r * sy;
      if (!(u >= 0 && v >= 0 && u < static_cast<float>(width - 1) && v < static_cast<float>(height - rows_below))) return false;
    }
  return true;
}

/// Whether an anchor's normal matrix H (over n samples) has a well-conditioned translation
/// block — a corner, not an edge: its smallest eigenvalue per sample above min_eigen.
MCVIO_HD bool anchorTextured(const double H[6][6], double n, double min_eigen) {
  const double tr = H[4][4] + H[5][5], det = H[4][4] * H[5][5] - H[4][5] * H[4][5];
  const double disc = tr * tr - 4 * det;
  const double min_eig = 0.5 * (tr - sqrt(disc > 0 ? disc : 0.0));
  return min_eig > min_eigen * n;
}

/// The robust iteration's photometric state: e = gain (s - level) - t.
struct AnchorPhotometry {
  double gain = 1, level = 0, scale = 1;  ///< scale: the residuals' (sets Huber's threshold)
};

/// First iteration: the gain matches the samples' spread to the template's, and the residuals'
/// scale comes from the NCC (sum e^2 = 2 |t|^2 (1 - NCC)). `s` = {sum d, sum d^2, sum d t} over
/// n samples d = s - c. False when the samples are uniform.
MCVIO_HD bool anchorStartPhotometry(const double s[3], double n, double c, float t_norm, AnchorPhotometry& ph) {
  const double dm0 = s[0] / n, ss0 = s[1] - s[0] * dm0;
  if (!(ss0 > 0)) return false;
  ph.gain = t_norm / sqrt(ss0);
  ph.level = c + dm0;
  const double ncc0 = s[2] / (sqrt(ss0) * t_norm), tt = static_cast<double>(t_norm) * t_norm;
  const double v = 2 * tt * (1 - ncc0) / n;
  ph.scale = sqrt(v > 1e-6 ? v : 1e-6);
  return true;
}

/// Huber's threshold k = huber_scale x the residuals' scale.
MCVIO_HD float anchorHuberThreshold(float huber_scale, const AnchorPhotometry& ph) {
  const double k = huber_scale * ph.scale;
  return static_cast<float>(k > 1e-3 ? k : 1e-3);
}

/// From the weighted sums {sum d, sum d^2, sum d t, sum w, sum w d, sum w d^2, sum w t,
/// sum w t^2}: the NCC of the plain samples, and the gain and level of the weighted ones.
/// False when the samples are uniform or every weight is zero.
MCVIO_HD bool anchorUpdatePhotometry(const double ws[8], double n, double c, float t_norm, AnchorPhotometry& ph, double& ncc) {
  const double dm = ws[0] / n, ss = ws[1] - ws[0] * dm;
  if (!(ss > 0) || !(ws[3] > 0)) return false;
  ncc = ws[2] / (sqrt(ss) * t_norm);
  const double dmw = ws[4] / ws[3], tmw = ws[6] / ws[3];
  const double ssw = ws[5] / ws[3] - dmw * dmw, ttw = ws[7] / ws[3] - tmw * tmw;
  if (ssw > 0 && ttw > 0) {
    ph.gain = sqrt(ttw / ssw);
    ph.level = c + dmw - tmw / ph.gain;  // e = gain (d - dmw) - (t - tmw)
  }
  return true;
}

/// The residuals' scale for the next iteration: 1.25 x their mean absolute value (sigma for
/// Gaussian residuals), which outliers inflate far less than the RMS.
MCVIO_HD void anchorUpdateScale(double abs_sum, double n, AnchorPhotometry& ph) { ph.scale = 1.25 * abs_sum / n; }

/// Least squares without weights: from {sum d, sum d^2, sum d t, sum SD_k d} the NCC and
/// b = sum SD e = gain (sum SD d - (mean - c) sum SD) - sum SD t. False when uniform.
MCVIO_HD bool anchorPlainError(const double sums[9], double n, float t_norm, const double sd_sum[6], const double sd_t[6],
                               double& ncc, double b[6]) {
  const double dm = sums[0] / n, ss = sums[1] - sums[0] * dm;
  if (!(ss > 0)) return false;
  const double gain = t_norm / sqrt(ss);
  ncc = sums[2] / (sqrt(ss) * t_norm);
  for (int k = 0; k < 6; ++k) b[k] = gain * (sums[3 + k] - dm * sd_sum[k]) - sd_t[k];
  return true;
}

/// Inverse compositional update W <- W o W(d)^-1 with d = (a11-1, a12, a21, a22-1, tx, ty) of
/// the increment. False when the increment is singular or the result not finite.
MCVIO_HD bool anchorComposeInverse(const double d[6], AffineWarp& w) {
  const double m11 = 1 + d[0], m12 = d[1], m21 = d[2], m22 = 1 + d[3];
  const double det = m11 * m22 - m12 * m21;
  if (!(fabs(det) > 1e-6)) return false;
  const double i11 = m22 / det, i12 = -m12 / det, i21 = -m21 / det, i22 = m11 / det;
  const double itx = -(i11 * d[4] + i12 * d[5]), ity = -(i21 * d[4] + i22 * d[5]);
  w.tx += w.a11 * itx + w.a12 * ity;
  w.ty += w.a21 * itx + w.a22 * ity;
  const double n11 = w.a11 * i11 + w.a12 * i21, n12 = w.a11 * i12 + w.a12 * i22;
  const double n21 = w.a21 * i11 + w.a22 * i21, n22 = w.a21 * i12 + w.a22 * i22;
  w.a11 = n11, w.a12 = n12, w.a21 = n21, w.a22 = n22;
#if defined(__CUDA_ARCH__)
  return isfinite(w.tx) && isfinite(w.ty);
#else
  return std::isfinite(w.tx) && std::isfinite(w.ty);
#endif
}

/// The verdict on a converged warp started at (qx, qy): accepted when it moved the point at
/// most max_shift and matches with at least min_ncc; `spent` when its deformation |A - I|
/// (sum of entries) is past max_deformation (the anchor no longer looks like the patch).
MCVIO_HD bool anchorAccepted(const AffineWarp& w, float qx, float qy, double ncc, float max_shift, float min_ncc,
                             float max_deformation, bool& spent) {
  const double shift = hypot(w.tx - qx, w.ty - qy);
  const double deform = fabs(w.a11 - 1) + fabs(w.a12) + fabs(w.a21) + fabs(w.a22 - 1);
  spent = deform > max_deformation;
  return !(shift > max_shift || ncc < min_ncc);
}

/// Lower factor L with H = L L^T of a 6x6 symmetric matrix; false if not positive definite.
MCVIO_HD bool cholesky6(const double H[6][6], double L[6][6]) {
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j <= i; ++j) {
      double s = H[i][j];
      for (int k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
      if (i == j) {
        if (!(s > 1e-9)) return false;
        L[i][i] = sqrt(s);
      } else {
        L[i][j] = s / L[j][j];
      }
    }
  return true;
}

/// Solves L L^T x = b. The diagonal's reciprocals first: six independent divisions instead of
/// twelve in the substitutions' dependency chain (the anchored refinement solves once an
/// iteration; the divisions' latency was most of its scalar work).
MCVIO_HD void solveCholesky6(const double L[6][6], const double b[6], double x[6]) {
  double inv[6], y[6];
  for (int i = 0; i < 6; ++i) inv[i] = 1.0 / L[i][i];
  for (int i = 0; i < 6; ++i) {
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= L[i][k] * y[k];
    y[i] = s * inv[i];
  }
  for (int i = 5; i >= 0; --i) {
    double s = y[i];
    for (int k = i + 1; k < 6; ++k) s -= L[k][i] * x[k];
    x[i] = s * inv[i];
  }
}

}  // namespace mcvio::fe
