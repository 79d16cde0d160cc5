#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test: the normal build, then the same suite
# under AddressSanitizer + UndefinedBehaviorSanitizer. Fails when any test fails.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
for mode in "" --sanitize; do
  dir=$("$root/scripts/build.sh" $mode)
  echo "== tests in $dir"
  (cd "$dir" && ctest --output-on-failure -j2)
done
