#!/usr/bin/env bash
# Renders the three README pictures in docs/images/ from a shared model: lit with its original
# normals, lit with normals recomputed by `voxnorm normals` (default method), and the compare view.
# Usage: scripts/readme-pictures.sh [VOXNORM_BINARY]   (default: build with scripts/build.sh)
# Needs ../shared/data (or $VOXNORM_SHARED_DATA); only the rendered PNGs land in the repository.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
voxnorm=${1:-}
if [ -z "$voxnorm" ]; then voxnorm="$("$root/scripts/build.sh")/apps/voxnorm/voxnorm"; fi
shared=${VOXNORM_SHARED_DATA:-$root/../shared/data}
model="$shared/vxl/rv_kamaz.vxl"          # its own palette is all zeros: the .pal below is used
palette="$shared/pal/vxlse_ra2_unittem.pal"
out="$root/docs/images"
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$out"
set -x
"$voxnorm" normals "$model" -o "$scratch/recomputed.vxl"
"$voxnorm" render "$model" --palette "$palette" --zoom 3 -o "$out/kamaz-original.png" --force
"$voxnorm" render "$scratch/recomputed.vxl" --palette "$palette" --zoom 3 -o "$out/kamaz-recomputed.png" --force
"$voxnorm" render "$model" --view compare --against "$scratch/recomputed.vxl" --palette "$palette" --zoom 3 \
  -o "$out/kamaz-compare.png" --force
