#!/usr/bin/env bash
# Configures and builds voxnorm into build/ (or build-asan/ with --sanitize). Prints the build dir.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir="$root/build"
extra=()
if [ "${1:-}" = "--sanitize" ]; then
  dir="$root/build-asan"
  extra=(-DVOXNORM_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVOXNORM_BUILD_BENCH=OFF)
fi
cmake -S "$root" -B "$dir" "${extra[@]}" >/dev/null
cmake --build "$dir" -j"$(nproc)" >&2
echo "$dir"
