#include "mcvio/frontend/vector_width.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "simd.hpp"

namespace mcvio::fe {

namespace {
bool cpuRunsAvx512Bodies() {
#if MCVIO_HAVE_AVX512_PATH
  // x86-64-v4's features, the ones the AVX-512 bodies are compiled for.
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512cd") &&
         __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
#else
  return false;
#endif
}

struct Choice {
  int lanes = simd::kLanes;
  const char* why = "";
};

Choice choose() {
  const bool avx512 = cpuRunsAvx512Bodies();
#if defined(__aarch64__)
  const char* without = "NEON: two 4-float instructions each";
#else
  const char* without = MCVIO_HAVE_AVX512_PATH ? "no AVX-512 on this CPU" : "this build";
#endif
  Choice c{avx512 ? 16 : simd::kLanes, avx512 ? "AVX-512" : without};
  if (const char* cap = std::getenv("MCVIO_MAX_VECTOR_LANES"); cap && *cap) {
    if (std::strcmp(cap, "8") == 0) {
      if (c.lanes > 8) c = {8, "capped by MCVIO_MAX_VECTOR_LANES"};
    } else if (std::strcmp(cap, "16") != 0) {
      std::fprintf(stderr, "mcvio: MCVIO_MAX_VECTOR_LANES='%s' ignored: expected 8 or 16\n", cap);
    }
  }
  return c;
}

const Choice& choice() {
  static const Choice c = choose();
  return c;
}
}  // namespace

int widestVectorLanes() { return choice().lanes; }

const char* vectorLanesReason() { return choice().why; }

}  // namespace mcvio::fe
