#!/usr/bin/env bash
# Fuzzes the readers of outside input (fuzz/: images, configs, calibrations, trajectory / IMU /
# PLY tables, a whole EuRoC folder) with clang's libFuzzer under ASan and UBSan.
# Usage: bash scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]   (default 60 s, every target)
# Each target starts from its checked-in corpus (fuzz/corpus/TARGET) and works in
# build-fuzz/corpus/TARGET; what it finds lands in build-fuzz/findings/TARGET/. A finding,
# once fixed, goes into fuzz/corpus/TARGET so the test suite's replay keeps checking it.
set -uo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(image config calibration tables dataset scenario tracker rosbag)
bash scripts/install-deps.sh --fuzz || exit 1
build=build-fuzz
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMCVIO_BUILD_FUZZERS=ON \
    -DMCVIO_BUILD_TESTS=OFF -DMCVIO_BUILD_BENCH=OFF -DMCVIO_WITH_CUDA=OFF > /dev/null || exit 1
fi
cmake --build "$build" --target "${targets[@]/#/fuzz_}" --parallel "$(nproc)" || exit 1
status=0
for t in "${targets[@]}"; do
  mkdir -p "$build/corpus/$t" "$build/findings/$t"
  seeds=("fuzz/corpus/$t")
  [ "$t" = scenario ] && seeds+=(share/scenarios)
  [ "$t" = rosbag ] && seeds+=(tests/data/rosbag)
  dict=()
  [ -f "fuzz/$t.dict" ] && dict=(-dict="fuzz/$t.dict")  # extreme values for a target's numbers
  # -rss_limit_mb: an input that makes a reader take 2 GiB is a finding (sizes trusted from a
  # header); -timeout: one that takes 10 s is a hang.
  "$build/fuzz/fuzz_$t" "$build/corpus/$t" "${seeds[@]}" "${dict[@]}" -max_total_time="$secs" -rss_limit_mb=2048 -timeout=10 \
    -max_len=8192 -artifact_prefix="$build/findings/$t/" -print_final_stats=1 > "$build/fuzz_$t.log" 2>&1
  rc=$?
  runs=$(grep -a 'stat::number_of_executed_units' "$build/fuzz_$t.log" | awk '{print $2}')
  if [ $rc -eq 0 ]; then
    echo "fuzz_$t: ${runs:-?} inputs in ${secs} s, no finding"
  else
    status=1
    echo "fuzz_$t: FINDING (exit $rc) — $(ls "$build/findings/$t" | head -3 | tr '\n' ' '); log: $build/fuzz_$t.log"
    grep -a -m1 -E 'FUZZ FINDING|runtime error|ERROR: (Address|libFuzzer)' "$build/fuzz_$t.log"
  fi
done
exit $status
