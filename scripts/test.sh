#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test: the fuzz targets (built and run briefly),
# the normal build, then the same suite under AddressSanitizer + UndefinedBehaviorSanitizer.
# Fails when any test fails.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
# The libFuzzer targets must build; a short smoke run of each (the long runs: scripts/fuzz.sh 600).
"$root/scripts/fuzz.sh" "${VOXNORM_FUZZ_SECONDS:-10}"
for mode in "" --sanitize; do
  dir=$("$root/scripts/build.sh" $mode)
  echo "== tests in $dir"
  (cd "$dir" && ctest --output-on-failure -j2)
done
