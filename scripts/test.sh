#!/usr/bin/env bash
# The whole test suite, from a fresh Debian 12 machine: installs what is missing, builds the
# release tree and runs every test, cross-builds the front-end core for 64-bit ARM and runs
# its ARM-specific tests under emulation, then builds an AddressSanitizer + UBSan tree and
# runs the unit tests again under it. Exit status is non-zero if anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)

bash scripts/install-deps.sh --arm64

echo "== release build"
bash scripts/build.sh build
echo "== release tests"
(cd build && ctest --output-on-failure -j"$(nproc)")

echo "== arm64: the front-end core cross-built, its tests under qemu"
bash scripts/arm64-check.sh

echo "== sanitizer build (ASan + UBSan)"
# -O1 -g1, the usual sanitizer level: at RelWithDebInfo's -O2 -g the instrumented Ceres/Eigen
# code made the slowest file (the initializer) take 392 s to compile alone, at -O1 -g1 177 s.
bash scripts/build.sh build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" \
  -DMCVIO_SANITIZE=ON -DMCVIO_BUILD_BENCH=OFF -DMCVIO_WITH_CUDA=OFF
echo "== sanitizer tests"
(cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --output-on-failure -j"$(nproc)" -L unit)

echo "== all tests passed in $(( $(date +%s) - start )) s"
