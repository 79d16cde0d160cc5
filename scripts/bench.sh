#!/usr/bin/env bash
# Builds voxnorm and runs the benchmark table, which also writes docs/performance.md.
#   scripts/bench.sh            full run (several minutes)
#   scripts/bench.sh --quick    fewer repeats, shorter time limit
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
dir=$("$root/scripts/build.sh")
cd "$root"
"$dir/bench/bench_table" --out docs/performance.md --cli "$dir/apps/voxnorm/voxnorm" "$@"
