#include "mcvio/frontend/anchor_refine.hpp"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif
#if defined(__aarch64__) && defined(__ARM_NEON)
#include <arm_neon.h>
#endif

#include "mcvio/frontend/kernels.hpp"
#include "mcvio/frontend/vector_width.hpp"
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

// Flat windows are padded to whole vectors of the widest kernels (16 lanes), so that one
// layout serves both widths (a 21-px window's 441 samples: 448 either way).
constexpr std::size_t kPadLanes = 16;
std::size_t paddedSize(int W) {
  const std::size_t n = static_cast<std::size_t>(W) * W;
  return (n + kPadLanes - 1) / kPadLanes * kPadLanes;
}

// The refinement's passes over the flat samples, written for N lanes and compiled at 8 and,
// where the build has the AVX-512 bodies, at 16 (the macro below), like LK's window loops.
//
// anchorSumsN: one pass over the warped samples s (flat, padded to whole lanes) with d = s - c,
// c a sample of the window (so that float sums of d^2 do not lose the contrast to the
// brightness): out = {sum d, sum d^2, sum d t, sum SD_k d for k < 6}, SD = the steepest-descent
// images (gx x, gx y, gy x, gy y, gx, gy). Padded entries have d = 0 and zero template and
// gradients.
template <int N>
__attribute__((always_inline)) inline void anchorSumsN(const float* samples, float c, const float* t, const float* gx,
                                                        const float* gy, const float* xs, const float* ys,
                                                        std::size_t padded, double out[9]) {
  using V = simd::Floats<N>;
  const auto load = simd::loadN<N>;
  const V cv = simd::splatN<N>(c);
  V sd = {}, sdd = {}, sdt = {}, b0 = {}, b1 = {}, b2 = {}, b3 = {}, b4 = {}, b5 = {};
  for (std::size_t k = 0; k < padded; k += N) {
    const V d = load(samples + k) - cv;
    sd += d;
    sdd += d * d;
    sdt += d * load(t + k);
    const V ex = load(gx + k) * d, ey = load(gy + k) * d, x = load(xs + k), y = load(ys + k);
    b0 += ex * x, b1 += ex * y, b2 += ey * x, b3 += ey * y, b4 += ex, b5 += ey;
  }
  const V all[9] = {sd, sdd, sdt, b0, b1, b2, b3, b4, b5};
  for (int i = 0; i < 9; ++i) out[i] = simd::sumN<N>(all[i]);
}

// The robust iteration's passes. d = s - c, e = gain (d - dm) - t, Huber's weight
// w = min(1, k / |e|), masked to the window (`inside`: 1 in it, 0 in the padding).
// anchorStatsN: the plain sums {sum d, sum d^2, sum d t} (the first iteration's gain).
template <int N>
__attribute__((always_inline)) inline void anchorStatsN(const float* samples, float c, const float* t, std::size_t padded,
                                                         double out[3]) {
  using V = simd::Floats<N>;
  const auto load = simd::loadN<N>;
  const V cv = simd::splatN<N>(c);
  V sd = {}, sdd = {}, sdt = {};
  for (std::size_t k = 0; k < padded; k += N) {
    const V d = load(samples + k) - cv;
    sd += d, sdd += d * d, sdt += d * load(t + k);
  }
  out[0] = simd::sumN<N>(sd), out[1] = simd::sumN<N>(sdd), out[2] = simd::sumN<N>(sdt);
}

// anchorWeightedStatsN: the plain sums as above (for the NCC) and the weighted ones under the
// current gain and offset: out = {sum d, sum d^2, sum d t, sum w, sum w d, sum w d^2, sum w t,
// sum w t^2}.
template <int N>
__attribute__((always_inline)) inline void anchorWeightedStatsN(const float* samples, float c, float gain, float dm, float k,
                                                                 const float* t, const float* inside, std::size_t padded,
                                                                 double out[8]) {
  using V = simd::Floats<N>;
  const auto load = simd::loadN<N>;
  const V cv = simd::splatN<N>(c), gv = simd::splatN<N>(gain), dmv = simd::splatN<N>(dm), kv = simd::splatN<N>(k);
  V sd = {}, sdd = {}, sdt = {}, sw = {}, swd = {}, swdd = {}, swt = {}, swtt = {};
  for (std::size_t i = 0; i < padded; i += N) {
    const V d = load(samples + i) - cv, tv = load(t + i);
    const V e = gv * (d - dmv) - tv, ae = e < 0 ? -e : e;
    const V w = kv / (ae > kv ? ae : kv) * load(inside + i);  // min(1, k / |e|), no division by 0
    sd += d, sdd += d * d, sdt += d * tv;
    const V wd = w * d, wt = w * tv;
    sw += w, swd += wd, swdd += wd * d, swt += wt, swtt += wt * tv;
  }
  const V all[8] = {sd, sdd, sdt, sw, swd, swdd, swt, swtt};
  for (int i = 0; i < 8; ++i) out[i] = simd::sumN<N>(all[i]);
}

// anchorHuberSumsN: out = {sum w SD_k e for k < 6, sum |e|}: w e is e inside the threshold and
// k sign(e) beyond it. Padded entries have zero template and gradients (no SD sums) and are
// masked out of the absolute sum.
template <int N>
__attribute__((always_inline)) inline void anchorHuberSumsN(const float* samples, float c, float gain, float dm, float k,
                                                             const float* t, const float* gx, const float* gy,
                                                             const float* xs, const float* ys, const float* inside,
                                                             std::size_t padded, double out[7]) {
  using V = simd::Floats<N>;
  const auto load = simd::loadN<N>;
  const V cv = simd::splatN<N>(c + dm), gv = simd::splatN<N>(gain), kv = simd::splatN<N>(k);
  V b0 = {}, b1 = {}, b2 = {}, b3 = {}, b4 = {}, b5 = {}, abs_sum = {};
  for (std::size_t i = 0; i < padded; i += N) {
    const V e = gv * (load(samples + i) - cv) - load(t + i);
    const V ae = e < 0 ? -e : e;
    abs_sum += ae * load(inside + i);
    const V we = ae > kv ? (e < 0 ? -kv : kv) : e;
    const V ex = load(gx + i) * we, ey = load(gy + i) * we, x = load(xs + i), y = load(ys + i);
    b0 += ex * x, b1 += ex * y, b2 += ey * x, b3 += ey * y, b4 += ex, b5 += ey;
  }
  const V all[7] = {b0, b1, b2, b3, b4, b5, abs_sum};
  for (int i = 0; i < 7; ++i) out[i] = simd::sumN<N>(all[i]);
}

// anchorNormalSumsN: an anchor's constant sums: the normal matrix H = sum SD SD^T (the lower
// triangle, 21 entries, row by row), sum SD and sum SD t. Float lanes are enough: H only sets
// the step of the inverse-compositional iteration, not where it converges.
template <int N>
__attribute__((always_inline)) inline void anchorNormalSumsN(const float* t, const float* gx, const float* gy, const float* xs,
                                                              const float* ys, std::size_t padded, double H[6][6],
                                                              double sd_sum[6], double sd_t[6]) {
  using V = simd::Floats<N>;
  const auto load = simd::loadN<N>;
  V h[21] = {}, s[6] = {}, st[6] = {};
  for (std::size_t k = 0; k < padded; k += N) {
    const V x = load(xs + k), y = load(ys + k), u = load(gx + k), v = load(gy + k), tv = load(t + k);
    const V sd[6] = {u * x, u * y, v * x, v * y, u, v};
    int e = 0;
    for (int r = 0; r < 6; ++r) {
      s[r] += sd[r];
      st[r] += sd[r] * tv;
      for (int q = 0; q <= r; ++q) h[e++] += sd[r] * sd[q];
    }
  }
  int e = 0;
  for (int r = 0; r < 6; ++r) {
    sd_sum[r] = simd::sumN<N>(s[r]);
    sd_t[r] = simd::sumN<N>(st[r]);
    for (int q = 0; q <= r; ++q) H[r][q] = H[q][r] = simd::sumN<N>(h[e++]);
  }
}

// Each width's kernels from one macro, so that the two cannot drift apart.
#define MCVIO_ANCHOR_KERNELS(N, TARGET)                                                                                     \
  TARGET void anchorSums##N(const float* samples, float c, const float* t, const float* gx, const float* gy,               \
                            const float* xs, const float* ys, std::size_t padded, double out[9]) {                         \
    anchorSumsN<N>(samples, c, t, gx, gy, xs, ys, padded, out);                                                            \
  }                                                                                                                        \
  TARGET void anchorStats##N(const float* samples, float c, const float* t, std::size_t padded, double out[3]) {           \
    anchorStatsN<N>(samples, c, t, padded, out);                                                                           \
  }                                                                                                                        \
  TARGET void anchorWeightedStats##N(const float* samples, float c, float gain, float dm, float k, const float* t,         \
                                     const float* inside, std::size_t padded, double out[8]) {                             \
    anchorWeightedStatsN<N>(samples, c, gain, dm, k, t, inside, padded, out);                                              \
  }                                                                                                                        \
  TARGET void anchorHuberSums##N(const float* samples, float c, float gain, float dm, float k, const float* t,             \
                                 const float* gx, const float* gy, const float* xs, const float* ys, const float* inside,  \
                                 std::size_t padded, double out[7]) {                                                      \
    anchorHuberSumsN<N>(samples, c, gain, dm, k, t, gx, gy, xs, ys, inside, padded, out);                                 \
  }                                                                                                                        \
  TARGET void anchorNormalSums##N(const float* t, const float* gx, const float* gy, const float* xs, const float* ys,      \
                                  std::size_t padded, double H[6][6], double sd_sum[6], double sd_t[6]) {                  \
    anchorNormalSumsN<N>(t, gx, gy, xs, ys, padded, H, sd_sum, sd_t);                                                      \
  }
MCVIO_ANCHOR_KERNELS(8, MCVIO_SIMD_CLONES)
#if MCVIO_HAVE_AVX512_PATH
MCVIO_ANCHOR_KERNELS(16, MCVIO_AVX512_TARGET)
#endif
#undef MCVIO_ANCHOR_KERNELS

// One width's kernels, as the refiner calls them.
struct AnchorKernels {
  decltype(&anchorSums8) sums;
  decltype(&anchorStats8) stats;
  decltype(&anchorWeightedStats8) weighted_stats;
  decltype(&anchorHuberSums8) huber_sums;
  decltype(&anchorNormalSums8) normal_sums;
};

const AnchorKernels& anchorKernels(int lanes) {
  static constexpr AnchorKernels k8{anchorSums8, anchorStats8, anchorWeightedStats8, anchorHuberSums8, anchorNormalSums8};
#if MCVIO_HAVE_AVX512_PATH
  static constexpr AnchorKernels k16{anchorSums16, anchorStats16, anchorWeightedStats16, anchorHuberSums16, anchorNormalSums16};
  if (lanes == 16) return k16;
#endif
  (void)lanes;
  return k8;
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

#if MCVIO_HAVE_AVX512_PATH
#define MCVIO_HAVE_PERMUTE_SAMPLER 1
#define MCVIO_VBMI_TARGET __attribute__((target("arch=x86-64-v4,avx512vbmi")))
// GCC 12's AVX-512 headers start many intrinsics from a self-initialised "undefined" vector,
// which -Wmaybe-uninitialized reports wherever they are inlined (a false positive, GCC bug
// 105593); silenced for these few functions only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// A window row's samples in float lanes from bytes picked by index: lanes 0-15 and 16-31 of
// two int vectors become the first 32 bytes of one, the byte permutes' index.
MCVIO_VBMI_TARGET inline __m512i byteIndex(__m512i lo, __m512i hi) {
  return _mm512_inserti32x4(_mm512_castsi128_si512(_mm512_cvtepi32_epi8(lo)), _mm512_cvtepi32_epi8(hi), 1);
}
MCVIO_VBMI_TARGET inline __m512 bytesAsFloats(__m512i bytes, int quarter) {
  const __m128i q = quarter == 0 ? _mm512_castsi512_si128(bytes) : _mm512_extracti32x4_epi32(bytes, 1);
  return _mm512_cvtepi32_ps(_mm512_cvtepu8_epi32(q));
}

// The side x side window at offsets (i - side/2, j - side/2), row by row, side <= 32: a
// row's samples lie within three image rows (for warps that turn a row by less than ~5
// degrees: 92-95 % of the tracker's rows) and 31 columns, so its pixels come from four
// 32-byte row loads and four byte permutes (vpermt2b) into that 128-byte table instead of
// 2 x side/8 gathers; other rows are gathered. Positions, weights and blends are the gather
// kernel's operations in the same order, so the floats are the same.
MCVIO_VBMI_TARGET void sampleWindowPermute(const GrayView& img, float tx, float ty, const float A[4], int side, float* out) {
  const int half = side / 2;
  const __m512 a0 = _mm512_set1_ps(A[0]), a1 = _mm512_set1_ps(A[1]), a2 = _mm512_set1_ps(A[2]), a3 = _mm512_set1_ps(A[3]);
  const __m512 ttx = _mm512_set1_ps(tx), tty = _mm512_set1_ps(ty);
  const __m512 iota = _mm512_setr_ps(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512 x0 = _mm512_sub_ps(iota, _mm512_set1_ps(static_cast<float>(half)));
  const __m512 x1 = _mm512_add_ps(x0, _mm512_set1_ps(16.f));
  const __mmask16 m0 = side >= 16 ? 0xffff : static_cast<__mmask16>((1u << side) - 1);
  const __mmask16 m1 = side > 16 ? static_cast<__mmask16>((1u << (side - 16)) - 1) : 0;
  const float xl = static_cast<float>(-half), xr = static_cast<float>(half);
  const std::ptrdiff_t buffer_end = static_cast<std::ptrdiff_t>(img.height - 1) * img.stride + img.width;
  for (int j = 0; j < side; ++j) {
    const float yj = static_cast<float>(j - half);
    const __m512 y = _mm512_set1_ps(yj);
    const __m512 u0 = _mm512_fmadd_ps(a1, y, _mm512_fmadd_ps(a0, x0, ttx)), u1 = _mm512_fmadd_ps(a1, y, _mm512_fmadd_ps(a0, x1, ttx));
    const __m512 v0 = _mm512_fmadd_ps(a3, y, _mm512_fmadd_ps(a2, x0, tty)), v1 = _mm512_fmadd_ps(a3, y, _mm512_fmadd_ps(a2, x1, tty));
    const __m512 fu0 = _mm512_floor_ps(u0), fu1 = _mm512_floor_ps(u1), fv0 = _mm512_floor_ps(v0), fv1 = _mm512_floor_ps(v1);
    const __m512 wx0 = _mm512_sub_ps(u0, fu0), wx1 = _mm512_sub_ps(u1, fu1), wy0 = _mm512_sub_ps(v0, fv0), wy1 = _mm512_sub_ps(v1, fv1);
    __m512 p00[2], p01[2], p10[2], p11[2];
    // The row's ends, by the lanes' own operations (correctly rounded, so monotone in x): its
    // extreme positions.
    const float ul = std::fma(A[1], yj, std::fma(A[0], xl, tx)), ur = std::fma(A[1], yj, std::fma(A[0], xr, tx));
    const float vl = std::fma(A[3], yj, std::fma(A[2], xl, ty)), vr = std::fma(A[3], yj, std::fma(A[2], xr, ty));
    const int c_lo = static_cast<int>(std::floor(std::min(ul, ur))), c_hi = static_cast<int>(std::floor(std::max(ul, ur)));
    const int r_lo = static_cast<int>(std::floor(std::min(vl, vr))), r_hi = static_cast<int>(std::floor(std::max(vl, vr)));
    const __m512i c0 = _mm512_cvttps_epi32(fu0), c1 = _mm512_cvttps_epi32(fu1);
    const __m512i r0 = _mm512_cvttps_epi32(fv0), r1 = _mm512_cvttps_epi32(fv1);
    const int span = r_hi - r_lo, cols = c_hi + 2 - c_lo;
    if (span <= 2 && cols <= 32 && c_lo >= 0 && r_lo >= 0) {
      // The image rows r_lo .. r_hi + 1 (at most four), 32 bytes from column c_lo each, packed
      // into a 128-byte table of two vectors; whole 32-byte loads where they stay inside the
      // image's buffer (masked loads cost more), none for rows no sample reads.
      const std::ptrdiff_t offset = static_cast<std::ptrdiff_t>(r_lo) * img.stride + c_lo;
      const __mmask32 partial = _cvtu32_mask32(~0u >> (32 - cols));
      __m256i rows[4];
      for (int k = 0; k < 4; ++k) {
        const std::ptrdiff_t at = offset + static_cast<std::ptrdiff_t>(k) * img.stride;
        if (k > span + 1)
          rows[k] = _mm256_setzero_si256();
        else if (at + 32 <= buffer_end)
          rows[k] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(img.data + at));
        else
          rows[k] = _mm256_maskz_loadu_epi8(partial, img.data + at);
      }
      const __m512i lo_rows = _mm512_inserti64x4(_mm512_castsi256_si512(rows[0]), rows[1], 1);
      const __m512i hi_rows = _mm512_inserti64x4(_mm512_castsi256_si512(rows[2]), rows[3], 1);
      // Byte index of a sample's top-left pixel: 32 x (row - r_lo) + column - c_lo (at most 94);
      // its right neighbour +1, the pixels below +32 and +33.
      const __m512i clo = _mm512_set1_epi32(c_lo), rlo = _mm512_set1_epi32(r_lo);
      const __m512i i0 = _mm512_add_epi32(_mm512_slli_epi32(_mm512_sub_epi32(r0, rlo), 5), _mm512_sub_epi32(c0, clo));
      const __m512i i1 = _mm512_add_epi32(_mm512_slli_epi32(_mm512_sub_epi32(r1, rlo), 5), _mm512_sub_epi32(c1, clo));
      const __m512i top_left = byteIndex(i0, i1);
      const __m512i top_right = _mm512_add_epi8(top_left, _mm512_set1_epi8(1));
      const __m512i bottom_left = _mm512_add_epi8(top_left, _mm512_set1_epi8(32));
      const __m512i bottom_right = _mm512_add_epi8(top_left, _mm512_set1_epi8(33));
      const __m512i top_l = _mm512_permutex2var_epi8(lo_rows, top_left, hi_rows);
      const __m512i top_r = _mm512_permutex2var_epi8(lo_rows, top_right, hi_rows);
      const __m512i bot_l = _mm512_permutex2var_epi8(lo_rows, bottom_left, hi_rows);
      const __m512i bot_r = _mm512_permutex2var_epi8(lo_rows, bottom_right, hi_rows);
      for (int h = 0; h < 2; ++h) {
        p00[h] = bytesAsFloats(top_l, h), p01[h] = bytesAsFloats(top_r, h);
        p10[h] = bytesAsFloats(bot_l, h), p11[h] = bytesAsFloats(bot_r, h);
      }
    } else {
      // A steep row: 32-bit gathers as the gather kernel's, masked to the row's lanes.
      const __m512i stride = _mm512_set1_epi32(img.stride), low = _mm512_set1_epi32(0xff);
      const int* base = reinterpret_cast<const int*>(img.data);
      const __m512i idx[2] = {_mm512_add_epi32(_mm512_mullo_epi32(r0, stride), c0), _mm512_add_epi32(_mm512_mullo_epi32(r1, stride), c1)};
      const __mmask16 m[2] = {m0, m1};
      for (int h = 0; h < 2; ++h) {
        const __m512i top = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), m[h], idx[h], base, 1);
        const __m512i bot = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), m[h], _mm512_add_epi32(idx[h], stride), base, 1);
        p00[h] = _mm512_cvtepi32_ps(_mm512_and_si512(top, low));
        p01[h] = _mm512_cvtepi32_ps(_mm512_and_si512(_mm512_srli_epi32(top, 8), low));
        p10[h] = _mm512_cvtepi32_ps(_mm512_and_si512(bot, low));
        p11[h] = _mm512_cvtepi32_ps(_mm512_and_si512(_mm512_srli_epi32(bot, 8), low));
      }
    }
    // Whole stores where they end inside the window: the lanes past a row's end land on the
    // next row's samples, which are written after them (masked stores cost more).
    const __m512 wx[2] = {wx0, wx1}, wy[2] = {wy0, wy1};
    const __mmask16 m[2] = {m0, m1};
    for (int h = 0; h < 2 && 16 * h < side; ++h) {
      const __m512 t = _mm512_fmadd_ps(wx[h], _mm512_sub_ps(p01[h], p00[h]), p00[h]);
      const __m512 b = _mm512_fmadd_ps(wx[h], _mm512_sub_ps(p11[h], p10[h]), p10[h]);
      const __m512 value = _mm512_fmadd_ps(wy[h], _mm512_sub_ps(b, t), t);
      const int first = j * side + 16 * h;
      if (first + 16 <= side * side)
        _mm512_storeu_ps(out + first, value);
      else
        _mm512_mask_storeu_ps(out + first, m[h], value);
    }
  }
}

#pragma GCC diagnostic pop

bool cpuHasVbmi() {
  static const bool has = __builtin_cpu_supports("avx512vbmi") && widestVectorLanes() == 16;
  return has;
}
#endif
#if defined(__aarch64__) && defined(__ARM_NEON)
#define MCVIO_HAVE_NEON_TABLE 1
// The side x side window (side >= 8) at offsets (i - side/2, j - side/2), row by row, eight
// samples at a time; a row's last group is its last eight samples (overlapping the one before
// it: the same floats written twice), so no lane leaves the window. Eight consecutive samples
// of a near-identity warp lie within three image rows and 15 columns, so their pixels come
// from four 16-byte row loads and table lookups (TBL over the 64 bytes) for the top-left,
// top-right, bottom-left and bottom-right pixels; wider or steeper groups, and groups too near
// the buffer's end for the loads, read their bytes one by one. Positions, weights and blends
// are the x86 kernels' fused operations in the same order, so the floats are theirs: ARM has
// no gathers, and without this the anchors would be sampled one scalar bilinear at a time.
void sampleWindowTable(const GrayView& img, float tx, float ty, const float A[4], int side, float* out) {
  const int half = side / 2;
  const float32x4_t iota[2] = {{0, 1, 2, 3}, {4, 5, 6, 7}};
  const std::ptrdiff_t stride = img.stride;
  const std::ptrdiff_t buffer_end = static_cast<std::ptrdiff_t>(img.height - 1) * stride + img.width;
  for (int j = 0; j < side; ++j) {
    const float32x4_t y = vdupq_n_f32(static_cast<float>(j - half));
    for (int first = 0; first < side; first += 8) {
      const int i0 = std::min(first, side - 8);
      float32x4_t wx[2], wy[2];
      int32x4_t c[2], r[2];
      for (int h = 0; h < 2; ++h) {
        const float32x4_t x = vaddq_f32(iota[h], vdupq_n_f32(static_cast<float>(i0 - half)));
        const float32x4_t u = vfmaq_n_f32(vfmaq_n_f32(vdupq_n_f32(tx), x, A[0]), y, A[1]);
        const float32x4_t v = vfmaq_n_f32(vfmaq_n_f32(vdupq_n_f32(ty), x, A[2]), y, A[3]);
        const float32x4_t fu = vrndmq_f32(u), fv = vrndmq_f32(v);
        wx[h] = vsubq_f32(u, fu), wy[h] = vsubq_f32(v, fv);
        c[h] = vcvtq_s32_f32(fu), r[h] = vcvtq_s32_f32(fv);
      }
      const int c_lo = std::min(vminvq_s32(c[0]), vminvq_s32(c[1])), c_hi = std::max(vmaxvq_s32(c[0]), vmaxvq_s32(c[1]));
      const int r_lo = std::min(vminvq_s32(r[0]), vminvq_s32(r[1])), r_hi = std::max(vmaxvq_s32(r[0]), vmaxvq_s32(r[1]));
      const std::ptrdiff_t at = static_cast<std::ptrdiff_t>(r_lo) * stride + c_lo;
      uint8x8_t tl, tr, bl, br;
      if (c_hi + 1 - c_lo <= 15 && r_hi - r_lo <= 2 && c_lo >= 0 && r_lo >= 0 && at + 3 * stride + 16 <= buffer_end) {
        const std::uint8_t* p = img.data + at;
        const uint8x16x4_t table = {{vld1q_u8(p), vld1q_u8(p + stride), vld1q_u8(p + 2 * stride), vld1q_u8(p + 3 * stride)}};
        // Byte index of a sample's top-left pixel: 16 (row - r_lo) + column - c_lo (at most 46).
        int16x4_t index[2];
        for (int h = 0; h < 2; ++h)
          index[h] = vmovn_s32(vaddq_s32(vshlq_n_s32(vsubq_s32(r[h], vdupq_n_s32(r_lo)), 4), vsubq_s32(c[h], vdupq_n_s32(c_lo))));
        const uint8x8_t i = vreinterpret_u8_s8(vmovn_s16(vcombine_s16(index[0], index[1])));
        tl = vqtbl4_u8(table, i), tr = vqtbl4_u8(table, vadd_u8(i, vdup_n_u8(1)));
        bl = vqtbl4_u8(table, vadd_u8(i, vdup_n_u8(16))), br = vqtbl4_u8(table, vadd_u8(i, vdup_n_u8(17)));
      } else {
        std::int32_t cs[8], rs[8];
        vst1q_s32(cs, c[0]), vst1q_s32(cs + 4, c[1]), vst1q_s32(rs, r[0]), vst1q_s32(rs + 4, r[1]);
        std::uint8_t b[4][8];
        for (int k = 0; k < 8; ++k) {
          const std::uint8_t* q = img.data + static_cast<std::ptrdiff_t>(rs[k]) * stride + cs[k];
          b[0][k] = q[0], b[1][k] = q[1], b[2][k] = q[stride], b[3][k] = q[stride + 1];
        }
        tl = vld1_u8(b[0]), tr = vld1_u8(b[1]), bl = vld1_u8(b[2]), br = vld1_u8(b[3]);
      }
      const uint16x8_t p[4] = {vmovl_u8(tl), vmovl_u8(tr), vmovl_u8(bl), vmovl_u8(br)};
      for (int h = 0; h < 2; ++h) {
        auto lane = [&](int k) {
          return vcvtq_f32_u32(vmovl_u16(h == 0 ? vget_low_u16(p[k]) : vget_high_u16(p[k])));
        };
        const float32x4_t p00 = lane(0), p01 = lane(1), p10 = lane(2), p11 = lane(3);
        const float32x4_t t = vfmaq_f32(p00, wx[h], vsubq_f32(p01, p00));
        const float32x4_t b = vfmaq_f32(p10, wx[h], vsubq_f32(p11, p10));
        vst1q_f32(out + static_cast<std::ptrdiff_t>(j) * side + i0 + 4 * h, vfmaq_f32(t, wy[h], vsubq_f32(b, t)));
      }
    }
  }
}
#endif

// Whether sampleAffineWindow takes its rows by byte permutes here (AVX-512 VBMI at 16 lanes).
bool sampleAffineWindowPermutes() {
#ifdef MCVIO_HAVE_PERMUTE_SAMPLER
  return cpuHasVbmi();
#else
  return false;
#endif
}
}  // namespace

const char* anchorSamplerName() {
  if (sampleAffineWindowPermutes()) return "byte permutes (AVX-512 VBMI)";
#ifdef MCVIO_HAVE_AVX2_GATHER
  if (cpuHasAvx2()) return "AVX2 gathers";
#endif
#ifdef MCVIO_HAVE_NEON_TABLE
  return "NEON table lookups";
#endif
  return "scalar";
}

void sampleAffineWindow(const GrayView& img, float tx, float ty, const float A[4], int side, const float* xs, const float* ys,
                        std::size_t count, float* out, bool allow_simd) {
  const float radius = static_cast<float>(side / 2);
#ifdef MCVIO_HAVE_PERMUTE_SAMPLER
  // Two rows below the window as the gathers need (a steep row's 32-bit gathers, above).
  if (allow_simd && side <= 32 && cpuHasVbmi() && warpInside(img, tx, ty, A, radius, 2)) {
    sampleWindowPermute(img, tx, ty, A, side, out);
    return;
  }
#endif
#ifdef MCVIO_HAVE_NEON_TABLE
  // One row below the window would do for the bottom pixels (the table's loads check the
  // buffer's end); two, as on x86, so that every vectorised sampler takes the same windows.
  if (allow_simd && side >= 8 && warpInside(img, tx, ty, A, radius, 2)) {
    sampleWindowTable(img, tx, ty, A, side, out);
    return;
  }
#endif
  sampleAffine(img, tx, ty, A, xs, ys, count, radius, out, allow_simd);
}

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
  (void)allow_simd, (void)radius;
  for (std::size_t k = 0; k < count; ++k)
    out[k] = bilinear(img, tx + A[0] * xs[k] + A[1] * ys[k], ty + A[2] * xs[k] + A[3] * ys[k]);
}

int AnchorRefiner::setLanes(int lanes) {
  lanes_ = usableVectorLanes(lanes);
  return lanes_;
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
  sampleAffineWindow(img, p.x, p.y, identity, P, rim_xs_.data(), rim_ys_.data(), rim_xs_.size(), rim.data(), o_.simd);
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
  anchorKernels(lanes_).normal_sums(a.t.data(), a.gx.data(), a.gy.data(), xs_.data(), ys_.data(), padded, H, a.sd_sum, a.sd_t);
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
  const AnchorKernels& kernels = anchorKernels(lanes_);
  for (int it = 0; it < o_.max_iterations; ++it) {
    const float A[4] = {static_cast<float>(w.a11), static_cast<float>(w.a12), static_cast<float>(w.a21), static_cast<float>(w.a22)};
    const float tx = static_cast<float>(w.tx), ty = static_cast<float>(w.ty);
    if (!warpInside(img, tx, ty, A, static_cast<float>(half))) return AnchorResult::OutOfImage;
    // Samples of the new image under the current warp; the padded entries are set to the
    // centre sample, the sums' reference, so that they add nothing.
    sampleAffineWindow(img, tx, ty, A, W, xs_.data(), ys_.data(), padded, samples_.data(), o_.simd);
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
        kernels.stats(samples_.data(), c, a.t.data(), padded, s3);
        if (!anchorStartPhotometry(s3, nd, c, a.t_norm, ph)) return AnchorResult::Singular;
      }
      const float k = anchorHuberThreshold(o_.huber_scale, ph);
      double ws[8];
      // The offset is kept as an absolute level: c, the sums' reference, moves with the warp.
      kernels.weighted_stats(samples_.data(), c, static_cast<float>(ph.gain), static_cast<float>(ph.level - c), k, a.t.data(),
                          inside_.data(), padded, ws);
      if (!anchorUpdatePhotometry(ws, nd, c, a.t_norm, ph, ncc)) return AnchorResult::Singular;
      kernels.huber_sums(samples_.data(), c, static_cast<float>(ph.gain), static_cast<float>(ph.level - c), k, a.t.data(), a.gx.data(),
                      a.gy.data(), xs_.data(), ys_.data(), inside_.data(), padded, b);
      anchorUpdateScale(b[6], nd, ph);
    } else {
      double sums[9];
      kernels.sums(samples_.data(), c, a.t.data(), a.gx.data(), a.gy.data(), xs_.data(), ys_.data(), padded, sums);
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
