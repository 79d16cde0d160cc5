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
# Against the peers, when Open3D and CGAL are installed (apt-get install libopen3d-dev libcgal-dev).
if cmake --build "$dir" --target peers_bench >/dev/null 2>&1; then
  {
    echo
    echo "## Against the peers (\`build/bench/peers_bench --meshes ../shared/data/meshes\`: 5 interleaved rounds, median per method)"
    "$dir/bench/peers_bench" --meshes "$root/../shared/data/meshes"
  } | tee -a docs/performance.md
else
  echo "bench.sh: peers_bench not built (install libopen3d-dev and libcgal-dev to compare with Open3D and CGAL)"
fi
