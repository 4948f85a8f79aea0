#!/bin/sh
# install_consumer: `cmake --install` the build into a scratch prefix, build tests/install/
# (a project of its own) against it, and run the example it builds on the test sequence.
# usage: check.sh BUILD_DIR SCRATCH_DIR DATASET CXX_COMPILER
set -eu
build=$1 scratch=$2 dataset=$3 cxx=$4
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$scratch"
cmake --install "$build" --prefix "$scratch/prefix" > "$scratch.install.log" 2>&1 || { cat "$scratch.install.log"; exit 1; }
cmake -S "$here" -B "$scratch/consumer" -DCMAKE_PREFIX_PATH="$scratch/prefix" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_COMPILER="$cxx"
cmake --build "$scratch/consumer"
"$scratch/consumer/odometry_live" "$dataset" > "$scratch/poses.tum"
n=$(awk 'NF == 8' "$scratch/poses.tum" | wc -l)
echo "$n poses from the installed package"
test "$n" -gt 200
rm -rf "$scratch" "$scratch.install.log"
