#!/usr/bin/env bash
# The front-end core on 64-bit ARM (a Jetson's, a Raspberry Pi's CPU), from an x86-64 Debian
# machine: cross-builds the dependency-free core (MCVIO_FRONTEND_ONLY=ON, no CUDA) with
# Debian's aarch64 compiler and runs its tests under qemu's user-mode emulation, so that the
# ARM paths (NEON vectors, the anchors' table-lookup sampler, unsigned char) build and give
# the tested answers. Emulation says nothing about speed.
# Usage: bash scripts/arm64-check.sh [all | TEST-NAME-PART...]
#   default: the tests that exercise what differs on ARM and run in about a minute under
#   emulation, and the CUDA emulator's (its fibers switch in ARM code); `all` runs every core
#   test (about 7 minutes with the build) and the emulator's.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${MCVIO_ARM64_BUILD:-build-arm64}

for tool in aarch64-linux-gnu-g++ qemu-aarch64; do
  command -v "$tool" >/dev/null || { echo "arm64-check: $tool missing (bash scripts/install-deps.sh --arm64)" >&2; exit 1; }
done

mkdir -p "$build"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DMCVIO_FRONTEND_ONLY=ON -DMCVIO_WITH_CUDA=OFF \
  -DCMAKE_SYSTEM_NAME=Linux -DCMAKE_SYSTEM_PROCESSOR=aarch64 \
  -DCMAKE_C_COMPILER=aarch64-linux-gnu-gcc -DCMAKE_CXX_COMPILER=aarch64-linux-gnu-g++ \
  -DCMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON -DCMAKE_DISABLE_FIND_PACKAGE_Ceres=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_Eigen3=ON -DCMAKE_DISABLE_FIND_PACKAGE_yaml-cpp=ON > "$build/configure.log" 2>&1 \
  || { tail -20 "$build/configure.log"; echo "arm64-check: configure failed ($build/configure.log)" >&2; exit 1; }
cmake --build "$build" --parallel "$(nproc)" --target test_frontend_core test_cuda_emulator test_cuda_engine_emulated

# Without names (or with `all`) the CUDA emulator's tests run too.
emulator=0
{ [ $# -eq 0 ] || [ "$1" = all ]; } && emulator=1
if [ $# -eq 0 ]; then
  # Test names (parts of them; ~65 s emulated): the shared kernels, the vectorised window
  # samplers and the engine's anchors (NEON table lookups), LK against its reference and on
  # shifts, Harris, the quad-tree, the pyramid.
  set -- "kernels:" "warped samples" "vectorised samples" "anchors, made in one image" "lk: one level" "lk: recovers" \
    "harris" "quadtree" "pyramid"
fi
[ "$1" = all ] && set -- ""
export QEMU_LD_PREFIX=/usr/aarch64-linux-gnu
status=0
for part in "$@"; do
  out=$(qemu-aarch64 "$build/tests/frontend/test_frontend_core" ${part:+"$part"}) || status=1
  echo "$out"
  # A name part that matches no test (a test renamed) must not pass unnoticed.
  if echo "$out" | tail -1 | grep -q '^0 passed, 0 failed, 0 skipped$'; then
    echo "arm64-check: no test matches '$part'" >&2
    status=1
  fi
done
# The CUDA emulator switches its fibers with ARM code of its own: its tests, and the CUDA
# engine's kernels run by it (~10 s emulated).
if [ $emulator -eq 1 ]; then
  for t in test_cuda_emulator test_cuda_engine_emulated; do
    qemu-aarch64 "$build/tests/frontend/$t" || status=1
  done
fi
exit $status
