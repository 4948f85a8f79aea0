#!/usr/bin/env bash
# The main job, from a fresh Debian 12 machine: installs what is missing, builds, and runs
# mcvio on its built-in default. Until the simulator and pipeline land this is the most
# complete thing that exists: import and check the EuRoC calibration, then read and check a
# dataset (the real EuRoC V1_01 frames if ../shared/data is present, else a tiny EuRoC
# folder this script writes itself).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh build
MCVIO=build/src/mcvio
out=${MCVIO_DEMO_OUT:-/tmp/mcvio-demo}
mkdir -p "$out"

data=${MCVIO_DATA:-../shared/data}
if [ -d "$data/euroc/V1_01_micro" ]; then
  dataset="$data/euroc/V1_01_micro"
else
  echo "demo: $data/euroc/V1_01_micro not found; using the test fixture dataset instead"
  dataset=$(bash scripts/make-tiny-dataset.sh "$out/tiny")
fi

echo "== mcvio config import $dataset"
"$MCVIO" config import "$dataset" --out "$out/mcvio.yaml"
"$MCVIO" config check "$out/mcvio.yaml"
echo "== mcvio info --dataset $dataset --check-images"
"$MCVIO" info --dataset "$dataset" --config "$out/mcvio.yaml" --check-images
echo "demo: outputs in $out"
