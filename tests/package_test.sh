#!/usr/bin/env bash
# Installs the built project into a scratch prefix and builds tests/consumer against it with
# find_package(voxnorm). Arguments: BUILD_DIR SOURCE_DIR.
set -euo pipefail
build=$1 source=$2
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cmake --install "$build" --prefix "$scratch/prefix" >/dev/null
cmake -S "$source/tests/consumer" -B "$scratch/consumer" -DCMAKE_PREFIX_PATH="$scratch/prefix" \
      -DCMAKE_CXX_FLAGS="${VOXNORM_CONSUMER_FLAGS:-}" >/dev/null
cmake --build "$scratch/consumer" >/dev/null
"$scratch/consumer/consumer"
test -x "$scratch/prefix/bin/voxnorm"
echo "find_package(voxnorm) consumer built and ran"
