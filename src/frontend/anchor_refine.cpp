#include "mcvio/frontend/anchor_refine.hpp"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

#include "mcvio/frontend/kernels.hpp"
#include "simd.hpp"

namespace mcvio::fe {

namespace {

// The kernels' bilinear sample (shared with LK and the CUDA engine).
float bilinear(const GrayView& img, float x, float y) {
  return sampleBilinear(img.data, img.stride, bilinearWeights(x, y), 0, 0);
}

bool warpInside(const GrayView& img, float tx, float ty, const float A[4], float r, int rows_below = 1) {
  return fe::warpInside(img.width, img.height, tx, ty, A, r, rows_below);
}

using simd::kLanes;
using simd::Lanes;

std::size_t paddedSize(int W) {
  const std::size_t n = static_cast<std::size_t>(W) * W;
  return (n + kLanes - 1) / kLanes * kLanes;
}

// One pass over the warped samples s (flat, padded to whole lanes) with d = s - c, c a sample
// of the window (so that float sums of d^2 do not lose the contrast to the brightness):
// out = {sum d, sum d^2, sum d t, sum SD_k d for k < 6}, SD = the steepest-descent images
// (gx x, gx y, gy x, gy y, gx, gy). Padded entries have d = 0 and zero template and gradients.
MCVIO_SIMD_CLONES
void anchorSums(const float* samples, float c, const float* t, const float* gx, const float* gy, const float* xs,
                const float* ys, std::size_t padded, double out[9]) {
  using simd::load;
  const Lanes cv = simd::splat(c);
  Lanes sd = {}, sdd = {}, sdt = {}, b0 = {}, b1 = {}, b2 = {}, b3 = {}, b4 = {}, b5 = {};
  for (std::size_t k = 0; k < padded; k += kLanes) {
    const Lanes d = load(samples + k) - cv;
    sd += d;
    sdd += d * d;
    sdt += d * load(t + k);
    const Lanes ex = load(gx + k) * d, ey = load(gy + k) * d, x = load(xs + k), y = load(ys + k);
    b0 += ex * x, b1 += ex * y, b2 += ey * x, b3 += ey * y, b4 += ex, b5 += ey;
  }
  out[0] = simd::sum(sd), out[1] = simd::sum(sdd), out[2] = simd::sum(sdt);
  out[3] = simd::sum(b0), out[4] = simd::sum(b1), out[5] = simd::sum(b2), out[6] = simd::sum(b3), out[7] = simd::sum(b4),
  out[8] = simd::sum(b5);
}

// The robust iteration's passes. d = s - c, e = gain (d - dm) - t, Huber's weight
// w = min(1, k / |e|), masked to the window (`inside`: 1 in it, 0 in the padding).
// anchorStats: the plain sums {sum d, sum d^2, sum d t} (the first iteration's gain).
MCVIO_SIMD_CLONES
void anchorStats(const float* samples, float c, const float* t, std::size_t padded, double out[3]) {
  using simd::load;
  const Lanes cv = simd::splat(c);
  Lanes sd = {}, sdd = {}, sdt = {};
  for (std::size_t k = 0; k < padded; k += kLanes) {
    const Lanes d = load(samples + k) - cv;
    sd += d, sdd += d * d, sdt += d * load(t + k);
  }
  out[0] = simd::sum(sd), out[1] = simd::sum(sdd), out[2] = simd::sum(sdt);
}

// The plain sums as above (for the NCC) and the weighted ones under the current gain and
// offset: out = {sum d, sum d^2, sum d t, sum w, sum w d, sum w d^2, sum w t, sum w t^2}.
MCVIO_SIMD_CLONES
void anchorWeightedStats(const float* samples, float c, float gain, float dm, float k, const float* t, const float* inside,
                         std::size_t padded, double out[8]) {
  using simd::load;
  const Lanes cv = simd::splat(c), gv = simd::splat(gain), dmv = simd::splat(dm), kv = simd::splat(k);
  Lanes sd = {}, sdd = {}, sdt = {}, sw = {}, swd = {}, swdd = {}, swt = {}, swtt = {};
  for (std::size_t i = 0; i < padded; i += kLanes) {
    const Lanes d = load(samples + i) - cv, tv = load(t + i);
    const Lanes e = gv * (d - dmv) - tv, ae = e < 0 ? -e : e;
    const Lanes w = kv / simd::max(ae, kv) * load(inside + i);  // min(1, k / |e|), no division by 0
    sd += d, sdd += d * d, sdt += d * tv;
    const Lanes wd = w * d, wt = w * tv;
    sw += w, swd += wd, swdd += wd * d, swt += wt, swtt += wt * tv;
  }
  out[0] = simd::sum(sd), out[1] = simd::sum(sdd), out[2] = simd::sum(sdt), out[3] = simd::sum(sw), out[4] = simd::sum(swd),
  out[5] = simd::sum(swdd), out[6] = simd::sum(swt), out[7] = simd::sum(swtt);
}

// out = {sum w SD_k e for k < 6, sum |e|}: w e is e inside the threshold and k sign(e)
// beyond it. Padded entries have zero template and gradients (no SD sums) and are masked
// out of the absolute sum.
MCVIO_SIMD_CLONES
void anchorHuberSums(const float* samples, float c, float gain, float dm, float k, const float* t, const float* gx,
                     const float* gy, const float* xs, const float* ys, const float* inside, std::size_t padded, double out[7]) {
  using simd::load;
  const Lanes cv = simd::splat(c + dm), gv = simd::splat(gain), kv = simd::splat(k);
  Lanes b0 = {}, b1 = {}, b2 = {}, b3 = {}, b4 = {}, b5 = {}, abs_sum = {};
  for (std::size_t i = 0; i < padded; i += kLanes) {
    const Lanes e = gv * (load(samples + i) - cv) - load(t + i);
    const Lanes ae = e < 0 ? -e : e;
    abs_sum += ae * load(inside + i);
    const Lanes we = ae > kv ? (e < 0 ? -kv : kv) : e;
    const Lanes ex = load(gx + i) * we, ey = load(gy + i) * we, x = load(xs + i), y = load(ys + i);
    b0 += ex * x, b1 += ex * y, b2 += ey * x, b3 += ey * y, b4 += ex, b5 += ey;
  }
  out[0] = simd::sum(b0), out[1] = simd::sum(b1), out[2] = simd::sum(b2), out[3] = simd::sum(b3), out[4] = simd::sum(b4),
  out[5] = simd::sum(b5), out[6] = simd::sum(abs_sum);
}

// An anchor's constant sums: the normal matrix H = sum SD SD^T (the lower triangle, 21
// entries, row by row), sum SD and sum SD t. Float lanes are enough: H only sets the step
// of the inverse-compositional iteration, not where it converges.
MCVIO_SIMD_CLONES
void anchorNormalSums(const float* t, const float* gx, const float* gy, const float* xs, const float* ys, std::size_t padded,
                      double H[6][6], double sd_sum[6], double sd_t[6]) {
  using simd::load;
  Lanes h[21] = {}, s[6] = {}, st[6] = {};
  for (std::size_t k = 0; k < padded; k += kLanes) {
    const Lanes x = load(xs + k), y = load(ys + k), u = load(gx + k), v = load(gy + k), tv = load(t + k);
    const Lanes sd[6] = {u * x, u * y, v * x, v * y, u, v};
    int e = 0;
    for (int r = 0; r < 6; ++r) {
      s[r] += sd[r];
      st[r] += sd[r] * tv;
      for (int q = 0; q <= r; ++q) h[e++] += sd[r] * sd[q];
    }
  }
  int e = 0;
  for (int r = 0; r < 6; ++r) {
    sd_sum[r] = simd::sum(s[r]);
    sd_t[r] = simd::sum(st[r]);
    for (int q = 0; q <= r; ++q) H[r][q] = H[q][r] = simd::sum(h[e++]);
  }
}


#if defined(__x86_64__) && defined(__GNUC__)
#define MCVIO_HAVE_AVX2_GATHER 1
// Eight samples per step: positions from the flat offsets, two 32-bit gathers per eight
// samples (each brings a pixel and its right neighbour), the bilinear blend in FMAs.
__attribute__((target("avx2,fma"))) void sampleAffineAvx2(const GrayView& img, float tx, float ty, const float A[4],
                                                           const float* xs, const float* ys, std::size_t count, float* out) {
  const __m256 a0 = _mm256_set1_ps(A[0]), a1 = _mm256_set1_ps(A[1]), a2 = _mm256_set1_ps(A[2]), a3 = _mm256_set1_ps(A[3]);
  const __m256 ttx = _mm256_set1_ps(tx), tty = _mm256_set1_ps(ty);
  const __m256i stride = _mm256_set1_epi32(img.stride), low = _mm256_set1_epi32(0xff);
  const int* base = reinterpret_cast<const int*>(img.data);
  for (std::size_t k = 0; k < count; k += 8) {
    const __m256 x = _mm256_loadu_ps(xs + k), y = _mm256_loadu_ps(ys + k);
    const __m256 u = _mm256_fmadd_ps(a1, y, _mm256_fmadd_ps(a0, x, ttx));
    const __m256 v = _mm256_fmadd_ps(a3, y, _mm256_fmadd_ps(a2, x, tty));
    const __m256 fu = _mm256_floor_ps(u), fv = _mm256_floor_ps(v);
    const __m256 wx = _mm256_sub_ps(u, fu), wy = _mm256_sub_ps(v, fv);
    const __m256i idx = _mm256_add_epi32(_mm256_mullo_epi32(_mm256_cvttps_epi32(fv), stride), _mm256_cvttps_epi32(fu));
    const __m256i top = _mm256_i32gather_epi32(base, idx, 1);
    const __m256i bottom = _mm256_i32gather_epi32(base, _mm256_add_epi32(idx, stride), 1);
    const __m256 p00 = _mm256_cvtepi32_ps(_mm256_and_si256(top, low));
    const __m256 p01 = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(top, 8), low));
    const __m256 p10 = _mm256_cvtepi32_ps(_mm256_and_si256(bottom, low));
    const __m256 p11 = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(bottom, 8), low));
    const __m256 t = _mm256_fmadd_ps(wx, _mm256_sub_ps(p01, p00), p00);
    const __m256 b = _mm256_fmadd_ps(wx, _mm256_sub_ps(p11, p10), p10);
    _mm256_storeu_ps(out + k, _mm256_fmadd_ps(wy, _mm256_sub_ps(b, t), t));
  }
}

bool cpuHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}
#endif
}  // namespace

void sampleAffine(const GrayView& img, float tx, float ty, const float A[4], const float* xs, const float* ys,
                  std::size_t count, float radius, float* out, bool allow_simd) {
#ifdef MCVIO_HAVE_AVX2_GATHER
  // The 32-bit gathers read four bytes from each sample's top-left pixel and from the pixel
  // below it: they need two rows below the window (a read past the right edge lands in the
  // next row), and count a multiple of 8, as the padded anchors' is.
  if (allow_simd && count % 8 == 0 && cpuHasAvx2() && warpInside(img, tx, ty, A, radius, 2)) {
    sampleAffineAvx2(img, tx, ty, A, xs, ys, count, out);
    return;
  }
#endif
  (void)allow_simd;
  for (std::size_t k = 0; k < count; ++k)
    out[k] = bilinear(img, tx + A[0] * xs[k] + A[1] * ys[k], ty + A[2] * xs[k] + A[3] * ys[k]);
}

AnchorRefiner::AnchorRefiner(const AnchorOptions& o) : o_(o) {
  const int W = o_.window, P = W + 2;
  // Offsets of the window and of the window with a one-pixel rim, flat and padded to whole
  // lanes (padding at the centre: a valid position whose samples are then overridden).
  auto offsets = [](int side, std::vector<float>& xs, std::vector<float>& ys) {
    const std::size_t padded = paddedSize(side);
    xs.assign(padded, 0.f);
    ys.assign(padded, 0.f);
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        xs[static_cast<std::size_t>(j) * side + i] = static_cast<float>(i - side / 2);
        ys[static_cast<std::size_t>(j) * side + i] = static_cast<float>(j - side / 2);
      }
  };
  offsets(W, xs_, ys_);
  inside_.assign(paddedSize(W), 0.f);
  std::fill(inside_.begin(), inside_.begin() + static_cast<std::ptrdiff_t>(W) * W, 1.f);
  offsets(P, rim_xs_, rim_ys_);
  samples_.assign(std::max(paddedSize(W), paddedSize(P)), 0.f);
}

void AnchorRefiner::makeAnchor(const GrayView& img, Point2f p, Anchor& a) const {
  const int W = o_.window, half = W / 2, P = W + 2;
  const float identity[4] = {1, 0, 0, 1};
  a.valid = false;
  std::copy(identity, identity + 4, a.A);
  if (!warpInside(img, p.x, p.y, identity, static_cast<float>(half + 1))) return;
  // Samples with a one-pixel rim for the central-difference gradients.
  std::vector<float>& rim = samples_;
  sampleAffine(img, p.x, p.y, identity, rim_xs_.data(), rim_ys_.data(), rim_xs_.size(), static_cast<float>(half + 1), rim.data(),
               o_.simd);
  const std::size_t n = static_cast<std::size_t>(W) * W, padded = paddedSize(W);
  a.t.assign(padded, 0.f);
  a.gx.assign(padded, 0.f);
  a.gy.assign(padded, 0.f);
  float mean = 0;
  for (int j = 0; j < W; ++j)
    for (int i = 0; i < W; ++i) {
      const float* c = &rim[static_cast<std::size_t>(j + 1) * P + i + 1];
      const std::size_t k = static_cast<std::size_t>(j) * W + i;
      a.t[k] = c[0];
      a.gx[k] = 0.5f * (c[1] - c[-1]);
      a.gy[k] = 0.5f * (c[P] - c[-P]);
      mean += c[0];
    }
  mean /= static_cast<float>(n);
  double tt = 0;
  for (std::size_t k = 0; k < n; ++k) {
    a.t[k] -= mean;
    tt += static_cast<double>(a.t[k]) * a.t[k];
  }
  double H[6][6];
  anchorNormalSums(a.t.data(), a.gx.data(), a.gy.data(), xs_.data(), ys_.data(), padded, H, a.sd_sum, a.sd_t);
  if (!anchorTextured(H, static_cast<double>(n), o_.min_eigen) || !cholesky6(H, a.L)) return;
  a.t_norm = static_cast<float>(std::sqrt(tt));
  a.valid = a.t_norm > 0;
}

AnchorResult AnchorRefiner::refine(const GrayView& img, Anchor& a, Point2f& q) const {
  if (!a.valid) return AnchorResult::Singular;
  const int W = o_.window, half = W / 2;
  const std::size_t n = static_cast<std::size_t>(W) * W, padded = paddedSize(W);
  const double nd = static_cast<double>(n);
  AffineWarp w{a.A[0], a.A[1], a.A[2], a.A[3], q.x, q.y};
  double ncc = 0;
  AnchorPhotometry ph;  // the robust iteration's gain, level and residual scale
  for (int it = 0; it < o_.max_iterations; ++it) {
    const float A[4] = {static_cast<float>(w.a11), static_cast<float>(w.a12), static_cast<float>(w.a21), static_cast<float>(w.a22)};
    const float tx = static_cast<float>(w.tx), ty = static_cast<float>(w.ty);
    if (!warpInside(img, tx, ty, A, static_cast<float>(half))) return AnchorResult::OutOfImage;
    // Samples of the new image under the current warp; the padded entries are set to the
    // centre sample, the sums' reference, so that they add nothing.
    sampleAffine(img, tx, ty, A, xs_.data(), ys_.data(), padded, static_cast<float>(half), samples_.data(), o_.simd);
    const float c = samples_[n / 2];
    std::fill(samples_.begin() + static_cast<std::ptrdiff_t>(n), samples_.begin() + static_cast<std::ptrdiff_t>(padded), c);
    // The gain matches the samples' spread to the template's; e = gain (s - level) - t.
    double b[7];
    if (o_.huber_scale > 0) {
      // Robust (Huber): the gain and offset from the weighted samples under the previous
      // iteration's estimate, so that samples which no longer fit (an occluder, a highlight)
      // neither set the gain nor pull the point with more than k each; k = huber_scale x the
      // residuals' scale (kernels.hpp). The normal matrix stays the unweighted, precomputed
      // one: steps are shorter where weights drop below 1, and the iteration stops where
      // sum w SD e = 0.
      if (it == 0) {
        double s3[3];
        anchorStats(samples_.data(), c, a.t.data(), padded, s3);
        if (!anchorStartPhotometry(s3, nd, c, a.t_norm, ph)) return AnchorResult::Singular;
      }
      const float k = anchorHuberThreshold(o_.huber_scale, ph);
      double ws[8];
      // The offset is kept as an absolute level: c, the sums' reference, moves with the warp.
      anchorWeightedStats(samples_.data(), c, static_cast<float>(ph.gain), static_cast<float>(ph.level - c), k, a.t.data(),
                          inside_.data(), padded, ws);
      if (!anchorUpdatePhotometry(ws, nd, c, a.t_norm, ph, ncc)) return AnchorResult::Singular;
      anchorHuberSums(samples_.data(), c, static_cast<float>(ph.gain), static_cast<float>(ph.level - c), k, a.t.data(), a.gx.data(),
                      a.gy.data(), xs_.data(), ys_.data(), inside_.data(), padded, b);
      anchorUpdateScale(b[6], nd, ph);
    } else {
      double sums[9];
      anchorSums(samples_.data(), c, a.t.data(), a.gx.data(), a.gy.data(), xs_.data(), ys_.data(), padded, sums);
      if (!anchorPlainError(sums, nd, a.t_norm, a.sd_sum, a.sd_t, ncc, b)) return AnchorResult::Singular;
    }
    double d[6];
    solveCholesky6(a.L, b, d);
    if (!anchorComposeInverse(d, w)) return AnchorResult::Singular;
    if (d[4] * d[4] + d[5] * d[5] < static_cast<double>(o_.epsilon * o_.epsilon)) break;
  }
  bool spent = false;
  if (!anchorAccepted(w, q.x, q.y, ncc, o_.max_shift_px, o_.min_ncc, o_.max_deformation, spent)) return AnchorResult::Rejected;
  // Past the deformation limit the anchor no longer looks like the patch it is matched to:
  // this refinement is kept, and the anchor is spent (renewed from the current image).
  if (spent) a.valid = false;
  q = {static_cast<float>(w.tx), static_cast<float>(w.ty)};
  a.A[0] = static_cast<float>(w.a11), a.A[1] = static_cast<float>(w.a12), a.A[2] = static_cast<float>(w.a21), a.A[3] = static_cast<float>(w.a22);
  return AnchorResult::Refined;
}

}  // namespace mcvio::fe
