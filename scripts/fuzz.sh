#!/usr/bin/env bash
# scripts/fuzz.sh [SECONDS]: builds fuzz_vxl, fuzz_hva and fuzz_normals with clang in build-fuzz and runs each for
# SECONDS (default 600), one after the other. Seeds and findings stay under build-fuzz.
set -euo pipefail

seconds="${1:-600}"
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$repo/build-fuzz"
shared_vxl="${VOXNORM_SHARED_DATA:-$repo/../shared/data}/vxl"

# No -Werror here: clang warns about things GCC does not, and the GCC builds already enforce warnings;
# this build is for finding crashes.
cmake -S "$repo" -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DVOXNORM_FUZZ=ON  -DVOXNORM_BUILD_TESTS=OFF -DVOXNORM_BUILD_BENCH=OFF
cmake --build "$build" -j "${JOBS:-2}" --target fuzz_vxl fuzz_hva fuzz_normals voxnorm_example

# Seed corpora: the example model, plus the real models beside the repository when they are there.
# libFuzzer adds the inputs it finds interesting to these folders, so they must not be in the repository.
corpus="$build/corpus"
mkdir -p "$corpus/vxl" "$corpus/hva" "$corpus/normals" "$build/seeds" "$build/artifacts"
"$build/apps/voxnorm/voxnorm-example" "$build/seeds/example.vxl"
cp "$build/seeds/example.vxl" "$corpus/vxl/"
cp "$build/seeds/example.hva" "$corpus/hva/"
shopt -s nullglob
real_models=("$shared_vxl"/*.vxl)
real_animations=("$shared_vxl"/*.hva)
shopt -u nullglob
if ((${#real_models[@]})); then cp "${real_models[@]}" "$corpus/vxl/"; fi
if ((${#real_animations[@]})); then cp "${real_animations[@]}" "$corpus/hva/"; fi
chmod -R u+w "$corpus"  # the shared files are read-only
echo "seeds: $(ls "$corpus/vxl" | wc -l) vxl, $(ls "$corpus/hva" | wc -l) hva"

# A reader that takes seconds on one input has a bug just like one that crashes, hence -timeout.
status=0
for format in vxl hva normals; do
  target="fuzz_$format"
  log="$build/$target.log"
  echo "== $target for ${seconds}s (log: $log)"
  code=0
  "$build/fuzz/$target" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
    -artifact_prefix="$build/artifacts/$target-" "$corpus/$format" >"$log" 2>&1 || code=$?
  if ((code == 0)); then
    echo "$target: $(grep -E '^Done [0-9]+ runs in [0-9]+ second' "$log" | tail -1)"
  else
    status=1
    echo "$target: FAILED (exit $code), last lines of $log:"
    tail -n 40 "$log"
  fi
  grep -E '^stat::(number_of_executed_units|peak_rss_mb)' "$log" || true
done
exit "$status"
