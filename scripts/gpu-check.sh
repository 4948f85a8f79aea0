#!/usr/bin/env bash
# GPU check, for a machine with an NVIDIA GPU, CMake, nvcc and a C++ compiler only (no
# Debian libraries): builds the standalone front-end core with the CUDA engine
# (MCVIO_FRONTEND_ONLY=ON, OpenCV/Ceres/Eigen/yaml-cpp disabled), runs the core and GPU
# tests (under compute-sanitizer memcheck and racecheck where the tool exists), runs the
# engine benchmark (cpu beside cuda, 1/2/4 cameras, 752x480 and 1280x1024, with and without
# the anchored refinement) and prints its table last. Full logs go to the folder given as $1
# (default: ./gpu-check-logs).
# Usage: bash scripts/gpu-check.sh [LOG_DIR] [FRAMES]
set -uo pipefail
cd "$(dirname "$0")/.."
logs=${1:-gpu-check-logs}
frames=${2:-100}
mkdir -p "$logs"
build=build-gpu
nvcc_path=$(command -v nvcc || echo /usr/local/cuda/bin/nvcc)
status=0
step() { echo "== $*"; }

step "configure (frontend only, CUDA on)"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DMCVIO_FRONTEND_ONLY=ON -DMCVIO_WITH_CUDA=ON \
  -DCMAKE_CUDA_COMPILER="$nvcc_path" \
  -DCMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON -DCMAKE_DISABLE_FIND_PACKAGE_Ceres=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_Eigen3=ON -DCMAKE_DISABLE_FIND_PACKAGE_yaml-cpp=ON > "$logs/configure.log" 2>&1 \
  || { echo "configure failed (see $logs/configure.log)"; tail -20 "$logs/configure.log"; exit 1; }
step "build"
cmake --build "$build" --parallel "$(nproc)" > "$logs/build.log" 2>&1 \
  || { echo "build failed (see $logs/build.log)"; tail -30 "$logs/build.log"; exit 1; }

step "core tests"
"$build/tests/frontend/test_frontend_core" > "$logs/test_core.log" 2>&1 || status=1
tail -1 "$logs/test_core.log"
step "the same GPU tests on the CPU emulator (what fails here and passes there is the GPU's)"
"$build/tests/frontend/test_cuda_engine_emulated" > "$logs/test_cuda_emulated.log" 2>&1 || status=1
tail -1 "$logs/test_cuda_emulated.log"
step "GPU tests"
"$build/tests/frontend/test_cuda_engine" > "$logs/test_cuda.log" 2>&1 || status=1
cat "$logs/test_cuda.log"
sanitizer=$(command -v compute-sanitizer || ls /usr/local/cuda/bin/compute-sanitizer 2>/dev/null || true)
if [ -n "$sanitizer" ]; then
  for tool in memcheck racecheck; do
    step "compute-sanitizer $tool"
    "$sanitizer" --tool "$tool" --error-exitcode 3 "$build/tests/frontend/test_cuda_engine" > "$logs/sanitizer_$tool.log" 2>&1 \
      && echo "$tool: clean" || { echo "$tool: FAILED (see $logs/sanitizer_$tool.log)"; status=1; }
  done
else
  echo "compute-sanitizer not found: memcheck/racecheck skipped"
fi

step "benchmark"
timeout 240 "$build/bench/frontend_engine_bench" "$frames" > "$logs/bench.log" 2>&1 || status=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > "$logs/gpu.txt" 2>/dev/null || echo "unknown GPU" > "$logs/gpu.txt"
echo
echo "GPU: $(cat "$logs/gpu.txt")"
cat "$logs/bench.log"
exit $status
