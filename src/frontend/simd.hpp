#pragma once
// SIMD for the CPU front-end without intrinsics: GCC/Clang vector types turn arithmetic on
// eight floats into AVX (or two SSE / NEON operations), and on x86-64 the hot loops are
// compiled twice (AVX2+FMA and the baseline) and picked at load time, so one binary is fast
// on a current CPU and still runs on any x86-64. CPU-only (kernels.hpp is what nvcc shares).
#include <cstdint>
#include <cstring>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define MCVIO_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
// AVX-512 bodies of the kernels written for any width (x86-64-v4: F, BW, CD, DQ, VL), used
// where widestVectorLanes() (vector_width.hpp) says the CPU runs them.
#define MCVIO_AVX512_TARGET __attribute__((target("arch=x86-64-v4")))
#define MCVIO_HAVE_AVX512_PATH 1
#else
#define MCVIO_SIMD_CLONES
#define MCVIO_HAVE_AVX512_PATH 0
#endif

namespace mcvio::fe::simd {

typedef float Lanes __attribute__((vector_size(32)));
typedef std::uint8_t Bytes8 __attribute__((vector_size(8)));
typedef std::uint16_t Shorts8 __attribute__((vector_size(16)));
typedef std::int32_t Ints8 __attribute__((vector_size(32)));
constexpr int kLanes = 8;

/// Eight bytes as floats, widened in steps (8 -> 16 -> 32 bit, then one conversion): GCC 12
/// scalarises the direct byte-to-float and byte-to-int conversions into per-byte inserts.
inline Lanes load8(const std::uint8_t* p) {
  Bytes8 b;
  std::memcpy(&b, p, sizeof b);
  return __builtin_convertvector(__builtin_convertvector(__builtin_convertvector(b, Shorts8), Ints8), Lanes);
}
inline Lanes load(const float* p) {
  Lanes v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store(float* p, Lanes v) { std::memcpy(p, &v, sizeof v); }
/// Every other lane of the sixteen floats a, b from lane First (0: the even ones, 1: the odd
/// ones). GCC and clang name the shuffle builtin differently; the core also builds with
/// clang, for the fuzz targets.
template <int First>
__attribute__((always_inline)) inline Lanes everyOtherLane(Lanes a, Lanes b) {
#if defined(__clang__)
  return __builtin_shufflevector(a, b, First, First + 2, First + 4, First + 6, First + 8, First + 10, First + 12, First + 14);
#else
  return __builtin_shuffle(a, b, Ints8{First, First + 2, First + 4, First + 6, First + 8, First + 10, First + 12, First + 14});
#endif
}
inline Lanes splat(float x) { return x - Lanes{}; }
inline float sum(Lanes v) {
  float s = 0;
  for (int i = 0; i < kLanes; ++i) s += v[i];
  return s;
}
inline Lanes max(Lanes a, Lanes b) { return a > b ? a : b; }
/// N floats in one vector, for the kernels written for any width (LK's window loops). A
/// 16-lane body is compiled only into functions built for AVX-512 (MCVIO_AVX512_TARGET),
/// where one instruction takes a whole 15-px window row. Harris' and the pyramid's row loops
/// gained nothing from 16 lanes (measured: they wait on memory) and stay at 8.
template <int N>
struct FloatVec {
  typedef float type __attribute__((vector_size(4 * N)));
};
template <int N>
using Floats = typename FloatVec<N>::type;
template <int N>
__attribute__((always_inline)) inline Floats<N> loadN(const float* p) {
  Floats<N> v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <int N>
__attribute__((always_inline)) inline void storeN(float* p, Floats<N> v) {
  std::memcpy(p, &v, sizeof v);
}
template <int N>
__attribute__((always_inline)) inline Floats<N> splatN(float x) {
  return x - Floats<N>{};
}
/// The lanes' sum: folded in halves down to eight lanes, then added in lane order as sum().
template <int N>
__attribute__((always_inline)) inline float sumN(Floats<N> v) {
  if constexpr (N > kLanes) {
    float s[N];
    std::memcpy(s, &v, sizeof s);
    for (int w = N / 2; w >= kLanes; w /= 2)
      for (int i = 0; i < w; ++i) s[i] += s[i + w];
    float t = 0;
    for (int i = 0; i < kLanes; ++i) t += s[i];
    return t;
  } else {
    float t = 0;
    for (int i = 0; i < N; ++i) t += v[i];
    return t;
  }
}

/// Whether no lane of a comparison's result is set.
inline bool none(Ints8 m) {
  std::uint64_t q[4];
  std::memcpy(q, &m, sizeof q);
  return (q[0] | q[1] | q[2] | q[3]) == 0;
}

}  // namespace mcvio::fe::simd
