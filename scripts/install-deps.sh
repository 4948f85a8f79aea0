#!/usr/bin/env bash
# Installs the Debian 12 packages mcvio needs to build and test. Idempotent: when everything
# is present it only checks (a second or so) and touches nothing. Needs root for apt-get.
# --arm64 adds the aarch64 cross compiler and qemu's user-mode emulation, for
# scripts/arm64-check.sh (the test suite runs it); --fuzz adds clang and its libFuzzer runtime,
# for scripts/fuzz.sh.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libceres-dev libopencv-dev libyaml-cpp-dev libpng-dev zlib1g-dev libdeflate-dev
  libbz2-dev liblz4-dev
  libspdlog-dev libfmt-dev libcli11-dev libtbb-dev nlohmann-json3-dev libnanoflann-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)
for arg in "$@"; do
  case "$arg" in
    --arm64) PACKAGES+=(g++-aarch64-linux-gnu qemu-user) ;;
    --fuzz) PACKAGES+=(clang libclang-rt-14-dev) ;;
    *) echo "install-deps: unknown option '$arg' (expected --arm64 or --fuzz)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: need root (or sudo) to install packages" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
