#include "mcvio/frontend/lk.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "mcvio/frontend/kernels.hpp"
#include "mcvio/frontend/vector_width.hpp"
#include "simd.hpp"

namespace mcvio::fe {

namespace {
// Whether a window of half-size `half` (plus one pixel for gradients and one for the
// bilinear neighbour) around (x, y) stays inside the padded buffer.
bool windowFits(const PaddedImage& img, float x, float y, int half) {
  const float lo = -static_cast<float>(kPyramidBorder) + half + 2;
  return x >= lo && y >= lo && x <= img.width - 1 - lo && y <= img.height - 1 - lo;
}
}  // namespace

namespace {
using simd::kLanes;

// N samples of a row blended horizontally at fraction fx: the first pass of the
// two-pass bilinear sample that lkErrorSums and lkTemplate share.
template <int N>
__attribute__((always_inline)) inline simd::Floats<N> blendRow(const float* p, simd::Floats<N> fx) {
  const simd::Floats<N> a = simd::loadN<N>(p);
  return a + fx * (simd::loadN<N>(p + 1) - a);
}

// The iteration loop: per window row, bilinear samples v of the new image, d = v - m_t, and
// the sums lkOffsetError needs (sum d, gx d, gy d), with the mean absolute residual under the
// previous iteration's offset md: e = (v - m_t) - md - (t - m_t) = d + (m_t - md) - t, the
// template as sampled. Rows are padded to a multiple of N lanes whose gradients, weights and
// template are zero, so the padding reads pixels but adds nothing. `img` is the level's float
// copy (PaddedImage::values).
template <int N>
__attribute__((always_inline)) inline void lkErrorSumsN(const float* img, int stride, const BilinearWeights& w, int W,
                                                         int chunks, const float* tmpl, const float* gx, const float* gy,
                                                         const float* weight, float t_mean, float md, float out[4]) {
  using V = simd::Floats<N>;
  V sd = {}, sx = {}, sy = {}, abs_sum = {};
  const auto load = simd::loadN<N>;
  // Bilinear in two passes, as in lkTemplate: each image row is blended horizontally once and
  // used by the two window rows it lies between.
  const V fxv = simd::splatN<N>(w.w01 + w.w11), fyv = simd::splatN<N>(w.w10 + w.w11);
  const V mt = simd::splatN<N>(t_mean), mdv = simd::splatN<N>(t_mean - md);
  const int row_len = chunks * N;
  V above[kMaxLkWindow / N + 1];
  const float* r = img + static_cast<std::ptrdiff_t>(w.y0) * stride + w.x0;
  for (int c = 0; c < chunks; ++c) above[c] = blendRow<N>(r + c * N, fxv);
  for (int j = 0; j < W; ++j) {
    r += stride;
    const std::size_t o = static_cast<std::size_t>(j) * row_len;
    for (int c = 0; c < chunks; ++c) {
      const int i = c * N;
      const V h = blendRow<N>(r + i, fxv), v = above[c] + fyv * (h - above[c]);
      above[c] = h;
      const V wt = load(weight + o + i);
      const V d = (v - mt) * wt;
      sd += d;
      sx += load(gx + o + i) * d;
      sy += load(gy + o + i) * d;
      const V e = d + mdv * wt - load(tmpl + o + i);
      abs_sum += e < 0 ? -e : e;
    }
  }
  out[0] = simd::sumN<N>(sd), out[1] = simd::sumN<N>(sx), out[2] = simd::sumN<N>(sy), out[3] = simd::sumN<N>(abs_sum);
}

// The template of one level: bilinear samples of the previous image over the window plus a
// one-pixel rim (rows of `rim_len` floats, a multiple of N), then central-difference
// gradients, the normal matrix [a b; b c], the template's mean t_mean and the sums
// lkOffsetError needs; the template is kept as sampled (lkErrorSums takes its mean out) and
// sum g (t - m_t) comes from the same pass as sum g t - m_t sum g. Outputs use the padded row
// layout of lkErrorSums; `weight` (1 inside the window, 0 in the padding) zeroes the padded
// lanes' gradients and template.
template <int N>
__attribute__((always_inline)) inline void lkTemplateN(const float* img, int stride, const BilinearWeights& w, int W,
                                                        int chunks, int rim_len, float* rim, const float* weight, float* t,
                                                        float* gx, float* gy, float& a_out, float& b_out, float& c_out,
                                                        LkPhotometry& ph, float& t_mean) {
  using V = simd::Floats<N>;
  const auto load = simd::loadN<N>;
  // Bilinear in two passes: each image row is blended horizontally once and used by the two
  // rim rows it lies between (half the loads of the four-tap form, the same weights).
  const float fx = w.w01 + w.w11, fy = w.w10 + w.w11;
  const V fxv = simd::splatN<N>(fx), fyv = simd::splatN<N>(fy);
  V above[kMaxLkWindow / N + 2];  // one per chunk of a rim row (row_len + N floats)
  const int rim_chunks = rim_len / N;
  const float* r = img + static_cast<std::ptrdiff_t>(w.y0) * stride + w.x0;
  for (int i = 0, c = 0; c < rim_chunks; i += N, ++c) above[c] = blendRow<N>(r + i, fxv);
  for (int j = 1; j <= W + 2; ++j) {
    r += stride;
    float* out = rim + static_cast<std::size_t>(j - 1) * rim_len;
    for (int i = 0, c = 0; c < rim_chunks; i += N, ++c) {
      const V h = blendRow<N>(r + i, fxv);
      simd::storeN<N>(out + i, above[c] + fyv * (h - above[c]));
      above[c] = h;
    }
  }
  const V half = simd::splatN<N>(0.5f);
  V a = {}, b = {}, c = {}, st = {}, sgx = {}, sgy = {}, sgxt = {}, sgyt = {};
  const int row_len = chunks * N;
  for (int j = 0; j < W; ++j) {
    const float* up = rim + static_cast<std::size_t>(j) * rim_len + 1;
    const float* mid = up + rim_len;
    const float* down = mid + rim_len;
    const std::size_t o = static_cast<std::size_t>(j) * row_len;
    for (int i = 0; i < row_len; i += N) {
      const V wt = load(weight + o + i);
      const V gxv = half * (load(mid + i + 1) - load(mid + i - 1)) * wt;
      const V gyv = half * (load(down + i) - load(up + i)) * wt;
      simd::storeN<N>(gx + o + i, gxv);
      simd::storeN<N>(gy + o + i, gyv);
      const V tv = load(mid + i) * wt;
      simd::storeN<N>(t + o + i, tv);
      st += tv;
      a += gxv * gxv;
      b += gxv * gyv;
      c += gyv * gyv;
      sgx += gxv, sgy += gyv, sgxt += gxv * tv, sgyt += gyv * tv;
    }
  }
  a_out = simd::sumN<N>(a);
  b_out = simd::sumN<N>(b);
  c_out = simd::sumN<N>(c);
  t_mean = simd::sumN<N>(st) / static_cast<float>(W * W);
  ph.gx_sum = simd::sumN<N>(sgx), ph.gy_sum = simd::sumN<N>(sgy);
  ph.gx_t = simd::sumN<N>(sgxt) - t_mean * ph.gx_sum, ph.gy_t = simd::sumN<N>(sgyt) - t_mean * ph.gy_sum;
}

// The two kernels at eight lanes (AVX2 clone and baseline) and, where the compiler can build
// it, at sixteen (AVX-512): a 15-px window row is then one vector instead of two. One macro
// writes each width's pair, so that the two cannot drift apart.
#define MCVIO_LK_KERNELS(N, TARGET)                                                                                   \
  TARGET void lkErrorSums##N(const float* img, int stride, const BilinearWeights& w, int W, int chunks,              \
                             const float* tmpl, const float* gx, const float* gy, const float* weight, float t_mean, \
                             float md, float out[4]) {                                                             \
    lkErrorSumsN<N>(img, stride, w, W, chunks, tmpl, gx, gy, weight, t_mean, md, out);                             \
  }                                                                                                                \
  TARGET void lkTemplate##N(const float* img, int stride, const BilinearWeights& w, int W, int chunks, int rim_len,  \
                            float* rim, const float* weight, float* t, float* gx, float* gy, float& a, float& b,     \
                            float& c, LkPhotometry& ph, float& t_mean) {                                             \
    lkTemplateN<N>(img, stride, w, W, chunks, rim_len, rim, weight, t, gx, gy, a, b, c, ph, t_mean);               \
  }
MCVIO_LK_KERNELS(8, MCVIO_SIMD_CLONES)
#if MCVIO_HAVE_AVX512_PATH
MCVIO_LK_KERNELS(16, MCVIO_AVX512_TARGET)
#endif
#undef MCVIO_LK_KERNELS

// One width's pair, as trackLevel calls it.
struct LkKernels {
  decltype(&lkErrorSums8) error_sums;
  decltype(&lkTemplate8) tmpl;
};

const LkKernels& lkKernels(int lanes) {
  static constexpr LkKernels k8{lkErrorSums8, lkTemplate8};
#if MCVIO_HAVE_AVX512_PATH
  static constexpr LkKernels k16{lkErrorSums16, lkTemplate16};
  if (lanes == 16) return k16;
#endif
  (void)lanes;
  return k8;
}
}  // namespace

int LkTracker::setLanes(int lanes) {
  lanes_ = usableVectorLanes(lanes);
  return lanes_;
}

LkStatus LkTracker::trackLevel(const PaddedImage& prev, const PaddedImage& next, Point2f p, Point2f& q, const LkOptions& o,
                               float* residual, int level) {
  // Image noise is averaged down 2x per level, its gradient variance 4x: so is the threshold
  // that tells texture from noise.
  const float min_eigen = o.min_eigen / static_cast<float>(1 << (2 * level));
  const int W = o.window, half = W / 2, P = W + 2;
  const int N = lanes_;
  const int chunks = (W + N - 1) / N, row_len = chunks * N;
  if (W > kMaxLkWindow) throw std::invalid_argument("LK window larger than " + std::to_string(kMaxLkWindow) + " px");
  if (!windowFits(prev, p.x, p.y, half)) return LkStatus::LeftImage;
  // Rim rows one chunk wider than the window rows, so the gradient loads at +-1 stay inside.
  const int rim_len = row_len + N;
  const std::size_t padded = static_cast<std::size_t>(W) * row_len;
  if (wv_.size() != padded || rim_.size() != static_cast<std::size_t>(P) * rim_len) {
    rim_.assign(static_cast<std::size_t>(P) * rim_len, 0.f);
    tv_.assign(padded, 0.f);
    gx_.assign(padded, 0.f);
    gy_.assign(padded, 0.f);
    wv_.assign(padded, 0.f);
    for (int j = 0; j < W; ++j)
      for (int i = 0; i < W; ++i) wv_[static_cast<std::size_t>(j) * row_len + i] = 1.f;
  }
  float a, b, c, t_mean;
  LkPhotometry ph;
  const LkKernels& kernels = lkKernels(N);
  kernels.tmpl(prev.valuesOrigin(), prev.stride, bilinearWeights(p.x - half - 1, p.y - half - 1), W, chunks, rim_len,
               rim_.data(), wv_.data(), tv_.data(), gx_.data(), gy_.data(), a, b, c, ph, t_mean);
  const float n = static_cast<float>(W * W);
  float mean_abs = 0, md = 0;
  for (int it = 0; it < o.max_iterations; ++it) {
    // The padded lanes read up to row_len - W more pixels to the right; the border and the
    // buffer's slack (PaddedImage) cover them.
    if (!windowFits(next, q.x, q.y, half)) return LkStatus::LeftImage;
    const BilinearWeights w = bilinearWeights(q.x - half, q.y - half);
    float sums[4], ex, ey;
    kernels.error_sums(next.valuesOrigin(), next.stride, w, W, chunks, tv_.data(), gx_.data(), gy_.data(), wv_.data(), t_mean,
                       md, sums);
    mean_abs = sums[3] / n;
    lkOffsetError(ph, n, sums[0], sums[1], sums[2], ex, ey, md);
    float dx, dy;
    if (!solveLk(a, b, c, ex, ey, n, min_eigen, dx, dy)) return LkStatus::LowTexture;
    q.x -= dx;
    q.y -= dy;
    if (!std::isfinite(q.x) || !std::isfinite(q.y)) return LkStatus::Diverged;
    if (lkConverged(dx, dy, level, o.epsilon, o.coarse_epsilon)) break;
  }
  if (residual) *residual = mean_abs;
  if (!windowFits(next, q.x, q.y, half)) return LkStatus::LeftImage;
  return LkStatus::Tracked;
}

namespace {
// Solves the symmetric positive definite 6x6 system H x = b; false if not SPD.
bool solve6(double H[6][6], double b[6], double x[6]) {
  double L[6][6] = {};
  if (!cholesky6(H, L)) return false;
  solveCholesky6(L, b, x);
  return true;
}
}  // namespace

bool LkTracker::refineAffine(const PaddedImage& prev, const PaddedImage& next, Point2f p, Point2f& q, float A[4],
                             const LkOptions& o) {
  // Inverse compositional affine LK: warp x -> q + A x for template offsets x around p.
  // Parameters (a11-1, a12, a21, a22-1, tx, ty); steepest-descent images from the template.
  const int W = o.window, half = W / 2, P = W + 2;
  if (prev.buffer.empty() || next.buffer.empty())
    throw std::logic_error("LK affine refinement: the pyramids were built without the base level's bytes");
  if (!windowFits(prev, p.x, p.y, half)) return false;
  tmpl_.resize(static_cast<std::size_t>(P) * P);
  {
    const BilinearWeights w = bilinearWeights(p.x - half - 1, p.y - half - 1);
    for (int j = 0; j < P; ++j)
      for (int i = 0; i < P; ++i) tmpl_[static_cast<std::size_t>(j) * P + i] = sampleBilinear(prev.origin(), prev.stride, w, i, j);
  }
  double H[6][6] = {};
  sd_.resize(static_cast<std::size_t>(W) * W * 6);
  for (int j = 0; j < W; ++j)
    for (int i = 0; i < W; ++i) {
      const float* mid = &tmpl_[static_cast<std::size_t>(j + 1) * P + i + 1];
      const double gx = 0.5 * (mid[1] - mid[-1]), gy = 0.5 * (mid[P] - mid[-P]);
      const double x = i - half, y = j - half;
      double* sd = &sd_[(static_cast<std::size_t>(j) * W + i) * 6];
      sd[0] = gx * x, sd[1] = gx * y, sd[2] = gy * x, sd[3] = gy * y, sd[4] = gx, sd[5] = gy;
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c <= r; ++c) H[r][c] += sd[r] * sd[c];
    }
  for (int r = 0; r < 6; ++r)
    for (int c = r + 1; c < 6; ++c) H[r][c] = H[c][r];
  double a11 = A[0], a12 = A[1], a21 = A[2], a22 = A[3], tx = q.x, ty = q.y;
  for (int it = 0; it < o.affine_iterations; ++it) {
    double b[6] = {};
    for (int j = 0; j < W; ++j)
      for (int i = 0; i < W; ++i) {
        const double x = i - half, y = j - half;
        const float u = static_cast<float>(tx + a11 * x + a12 * y), v = static_cast<float>(ty + a21 * x + a22 * y);
        if (!windowFits(next, u, v, 1)) return false;
        const BilinearWeights w = bilinearWeights(u, v);
        const double e = sampleBilinear(next.origin(), next.stride, w, 0, 0) - tmpl_[static_cast<std::size_t>(j + 1) * P + i + 1];
        const double* sd = &sd_[(static_cast<std::size_t>(j) * W + i) * 6];
        for (int r = 0; r < 6; ++r) b[r] += sd[r] * e;
      }
    double d[6], Hc[6][6];
    std::memcpy(Hc, H, sizeof H);
    if (!solve6(Hc, b, d)) return false;
    // Compose with the inverse of the increment: M <- M * inv(I + D, t_d).
    const double m11 = 1 + d[0], m12 = d[1], m21 = d[2], m22 = 1 + d[3];
    const double det = m11 * m22 - m12 * m21;
    if (std::abs(det) < 1e-6) return false;
    const double i11 = m22 / det, i12 = -m12 / det, i21 = -m21 / det, i22 = m11 / det;
    const double itx = -(i11 * d[4] + i12 * d[5]), ity = -(i21 * d[4] + i22 * d[5]);
    const double n11 = a11 * i11 + a12 * i21, n12 = a11 * i12 + a12 * i22;
    const double n21 = a21 * i11 + a22 * i21, n22 = a21 * i12 + a22 * i22;
    tx += a11 * itx + a12 * ity;
    ty += a21 * itx + a22 * ity;
    a11 = n11, a12 = n12, a21 = n21, a22 = n22;
    if (d[4] * d[4] + d[5] * d[5] < o.epsilon * o.epsilon && std::abs(d[0]) + std::abs(d[1]) + std::abs(d[2]) + std::abs(d[3]) < 1e-4)
      break;
  }
  if (!std::isfinite(tx) || !std::isfinite(ty)) return false;
  q = {static_cast<float>(tx), static_cast<float>(ty)};
  A[0] = static_cast<float>(a11), A[1] = static_cast<float>(a12), A[2] = static_cast<float>(a21), A[3] = static_cast<float>(a22);
  return true;
}

void LkTracker::track(const ImagePyramid& prev, const ImagePyramid& next, const std::vector<Point2f>& points,
                      std::vector<Point2f>& estimates, std::vector<LkStatus>& status, const LkOptions& o, int top_level,
                      std::vector<float>* residual, int finest_level) {
  status.assign(points.size(), LkStatus::Tracked);
  if (residual) residual->assign(points.size(), 0.f);
  for (std::size_t k = 0; k < points.size(); ++k) {
    const float top_scale = 1.0f / static_cast<float>(1 << top_level);
    Point2f q{estimates[k].x * top_scale, estimates[k].y * top_scale};
    LkStatus s = LkStatus::Tracked;
    float res = 0;
    for (int L = top_level; L >= finest_level; --L) {
      const float scale = 1.0f / static_cast<float>(1 << L);
      s = trackLevel(prev.level(L), next.level(L), {points[k].x * scale, points[k].y * scale}, q, o, &res, L);
      if (s != LkStatus::Tracked) break;
      if (L > 0) q = {2.0f * q.x, 2.0f * q.y};
    }
    if (finest_level > 1) q = {q.x * static_cast<float>(1 << (finest_level - 1)), q.y * static_cast<float>(1 << (finest_level - 1))};
    if (s == LkStatus::Tracked && o.affine_iterations > 0 && finest_level == 0) {
      float A[4] = {1, 0, 0, 1};
      Point2f refined = q;
      if (refineAffine(prev.level(0), next.level(0), points[k], refined, A, o)) q = refined;
    }
    const PaddedImage& base = next.level(0);
    if (s == LkStatus::Tracked && (q.x < 0 || q.y < 0 || q.x > base.width - 1 || q.y > base.height - 1)) s = LkStatus::LeftImage;
    if (s == LkStatus::Tracked && res > o.max_residual) s = LkStatus::Diverged;
    status[k] = s;
    estimates[k] = q;
    if (residual) (*residual)[k] = res;
  }
}

}  // namespace mcvio::fe
