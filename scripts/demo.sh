#!/usr/bin/env bash
# The main job, from a fresh Debian 12 machine: installs what is missing, builds, and runs
# mcvio on its built-in default, a simulated two-camera sequence (`euroc-like`):
#   simulate -> check the dataset -> run the VIO -> evaluate against the ground truth ->
#   HTML report -> front-end benchmark (cpu beside the VINS-Mono baseline).
# MCVIO_DEMO_INIT picks the initialisation (default auto: the built-in initializer;
# groundtruth starts from the simulated truth).
# Outputs go to $MCVIO_DEMO_OUT (default /tmp/mcvio-demo); MCVIO_DEMO_DURATION sets the
# length in seconds (default 20).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh build
MCVIO=build/src/mcvio
out=${MCVIO_DEMO_OUT:-/tmp/mcvio-demo}
duration=${MCVIO_DEMO_DURATION:-20}
rm -rf "$out/euroc-like"
mkdir -p "$out"

echo "== mcvio simulate --scenario euroc-like --duration $duration"
"$MCVIO" simulate --scenario euroc-like --duration "$duration" --out "$out/euroc-like"
echo "== mcvio info --dataset $out/euroc-like"
"$MCVIO" info --dataset "$out/euroc-like"
echo "== mcvio run --dataset $out/euroc-like --out $out/run"
"$MCVIO" run --dataset "$out/euroc-like" --init "${MCVIO_DEMO_INIT:-auto}" --out "$out/run"
echo "== mcvio eval (posyaw alignment, evo association)"
"$MCVIO" eval --groundtruth "$out/euroc-like/mav0/state_groundtruth_estimate0/data.csv" \
  --estimate "$out/run/trajectory.tum" --align posyaw --rpe 1,2
echo "== mcvio report --run $out/run"
"$MCVIO" report --run "$out/run"
echo "== mcvio bench frontend --dataset $out/euroc-like --frontend cpu,cpu:fast,opencv (both profiles beside the opencv baseline)"
"$MCVIO" bench frontend --dataset "$out/euroc-like" --frontend cpu,cpu:fast,opencv
echo "demo: outputs in $out (open $out/run/report.html in a browser)"
