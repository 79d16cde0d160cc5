#!/usr/bin/env bash
# Installs the Debian 12 packages voxnorm needs to build and test, only those that are missing.
set -euo pipefail
packages=(
  cmake g++ make            # the build
  libgtest-dev libgmock-dev # tests (GoogleTest)
  libbenchmark-dev          # bench/ (Google Benchmark)
  libcli11-dev              # the CLI's argument parsing
  nlohmann-json3-dev        # --json output
  libeigen3-dev             # 3x3 symmetric eigenvectors (covariance, pca, default methods)
  libpng-dev                # PNG previews (voxnorm render)
  libfftw3-dev              # the FFT summation at large radii (optional: -DVOXNORM_WITH_FFTW=OFF; FFTW is GPL-2+)
  clang libclang-rt-14-dev  # libFuzzer targets (scripts/fuzz.sh)
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
