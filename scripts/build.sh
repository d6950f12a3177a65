#!/usr/bin/env bash
# Builds geoalign (Release, warnings on): the program is build/geoalign.
#   --sanitize   ASan+UBSan build in build-asan/
#   --debug      Debug build
#   --build-dir D
#   --target T   build one target only
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=build
build_type=Release
sanitize=OFF
target=()
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize) sanitize=ON; build_dir=build-asan; build_type=RelWithDebInfo ;;
    --debug) build_type=Debug ;;
    --build-dir) build_dir="$2"; shift ;;
    --target) target=(--target "$2"); shift ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "build.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done

generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ ! -f "$build_dir/CMakeCache.txt" ]; then
  cmake -S . -B "$build_dir" "${generator[@]}" -DCMAKE_BUILD_TYPE="$build_type" \
    -DGEOALIGN_SANITIZE="$sanitize"
else
  cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE="$build_type" -DGEOALIGN_SANITIZE="$sanitize" >/dev/null
fi
cmake --build "$build_dir" -j "$(nproc)" "${target[@]}"
