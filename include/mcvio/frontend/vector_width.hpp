#pragma once
// The vector width of the CPU front-end's LK window loops and anchored-refinement passes. They
// are written once for N float lanes and compiled at 8 (AVX2, or two SSE / NEON operations)
// and, in x86-64 builds with GCC, also at 16 for CPUs with AVX-512 (x86-64-v4), where a 15-px
// window row is one vector instead of two (LK 5-15 % faster, the tracker ~4 %: docs/benchmarks.md). The width is
// picked once at run time; the environment variable MCVIO_MAX_VECTOR_LANES=8 caps it (to
// compare the two on one machine), and tests ask for each.

namespace mcvio::fe {

/// 16 where this build has the AVX-512 bodies and the CPU runs them (and
/// MCVIO_MAX_VECTOR_LANES does not say 8), else 8.
int widestVectorLanes();
/// Why widestVectorLanes() is what it is, in words ("AVX-512", "no AVX-512 on this CPU",
/// "this build", on ARM "NEON: two 4-float instructions each", "capped by
/// MCVIO_MAX_VECTOR_LANES"), for the benchmarks' output.
const char* vectorLanesReason();

/// The width to use for a request: 8 for anything below 16, else widestVectorLanes().
inline int usableVectorLanes(int requested) { return requested >= 16 ? widestVectorLanes() : 8; }

}  // namespace mcvio::fe
