#!/usr/bin/env bash
# The README demo: builds voxnorm, writes the bundled example model (all normals 0), and runs
# info, convert, normals and render on it.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
dir=$("$root/scripts/build.sh")
out="$root/build/demo"
mkdir -p "$out"
"$dir/apps/voxnorm/voxnorm-example" "$out/tank.vxl"
set -x
"$dir/apps/voxnorm/voxnorm" info "$out/tank.vxl"
"$dir/apps/voxnorm/voxnorm" convert "$out/tank.vxl" -o "$out/tank-copy.vxl" --force
cmp "$out/tank.vxl" "$out/tank-copy.vxl" && cmp "$out/tank.hva" "$out/tank-copy.hva"
"$dir/apps/voxnorm/voxnorm" normals "$out/tank.vxl" -o "$out/tank-normals.vxl" --force --json
"$dir/apps/voxnorm/voxnorm" info "$out/tank-normals.vxl"
"$dir/apps/voxnorm/voxnorm" render "$out/tank-normals.vxl" -o "$out/tank-normals.png" --force
"$dir/apps/voxnorm/voxnorm" render "$out/tank.vxl" --view compare --against "$out/tank-normals.vxl" -o "$out/tank-compare.png" --force
set +x
echo "demo: previews in $out/tank-normals.png and $out/tank-compare.png"
