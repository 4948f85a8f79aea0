#pragma once
// SIMD for the CPU front-end without intrinsics: GCC/Clang vector types turn arithmetic on
// eight floats into AVX (or two SSE / NEON operations), and on x86-64 the hot loops are
// compiled twice (AVX2+FMA and the baseline) and picked at load time, so one binary is fast
// on a current CPU and still runs on any x86-64. CPU-only (kernels.hpp is what nvcc shares).
#include <cstdint>
#include <cstring>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define MCVIO_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define MCVIO_SIMD_CLONES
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
inline Lanes splat(float x) { return x - Lanes{}; }
inline float sum(Lanes v) {
  float s = 0;
  for (int i = 0; i < kLanes; ++i) s += v[i];
  return s;
}
inline Lanes max(Lanes a, Lanes b) { return a > b ? a : b; }
/// Whether no lane of a comparison's result is set.
inline bool none(Ints8 m) {
  std::uint64_t q[4];
  std::memcpy(q, &m, sizeof q);
  return (q[0] | q[1] | q[2] | q[3]) == 0;
}

}  // namespace mcvio::fe::simd
