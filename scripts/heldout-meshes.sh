#!/usr/bin/env bash
# Accuracy on meshes the project was not developed on: 29 closed meshes from the CGAL example data
# in Debian's libcgal-demo package (CC0, like ../shared/data/meshes), fetched with
# `apt-get download` into a temporary folder (nothing is kept in the repository), voxelized at
# 64 voxels like the shared ones, and scored by `voxnorm eval`.
#   scripts/heldout-meshes.sh [METHODS]     default: default,cubed,gaussian,covariance
# Exits 0 without scoring (and says so) when the package cannot be downloaded.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
methods=${1:-default,cubed,gaussian,covariance}
# The first 16 have been the held-out set since session 5; the 13 after them were added in
# session 8 (the package's other closed meshes in plain OFF with a consistent outward winding:
# lion and mushroom score most voxels as flipped, so their triangles face inward in places;
# cactus and dino are COFF, which the reader could not read when the set was chosen; it can
# since, and they are left out to keep the set as it was measured).
meshes=(anchor armadillo bull bunny00 camel cheese couplingdown dragknob elk femur hand homer joint pig star turbine
        3torus bear diplodocus double-torus-example eight handle helmet man oblong pinion spool triceratops tripod)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
if ! apt-get download libcgal-demo >/dev/null 2>&1; then
  echo "heldout-meshes.sh: could not download libcgal-demo (no package source?); nothing scored"
  exit 0
fi
dpkg-deb -x libcgal-demo_*.deb deb
tar xzf deb/usr/share/doc/libcgal-dev/data.tar.gz data/meshes
mkdir picked
for m in "${meshes[@]}"; do cp "data/meshes/$m.off" picked/; done
cli="$root/build/apps/voxnorm/voxnorm"
[ -x "$cli" ] || cli=$("$root/scripts/build.sh")/apps/voxnorm/voxnorm
"$cli" eval --methods "$methods" --meshes picked | awk 'NR == 1 || $2 == "mesh"'
