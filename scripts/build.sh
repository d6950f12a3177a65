#!/usr/bin/env bash
# Builds geoalign (Release, warnings on): the program is build/geoalign.
#   --sanitize   ASan+UBSan build in build-asan/
#   --debug      Debug build
#   --werror     warnings are errors (GEOALIGN_WERROR; on by itself when CI=true)
#   --build-dir D
#   --target T   build one target only
# Uses ccache when it is installed (CMAKE_CXX_COMPILER_LAUNCHER), unless
# CMAKE_CXX_COMPILER_LAUNCHER is set in the environment (empty: no launcher).
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=build
build_type=Release
sanitize=OFF
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
target=()
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize) sanitize=ON; build_dir=build-asan; build_type=RelWithDebInfo ;;
    --debug) build_type=Debug ;;
    --werror) werror=ON ;;
    --build-dir) build_dir="$2"; shift ;;
    --target) target=(--target "$2"); shift ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "build.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done

options=(-DCMAKE_BUILD_TYPE="$build_type" -DGEOALIGN_SANITIZE="$sanitize" -DGEOALIGN_WERROR="$werror")
if [ -n "${CMAKE_CXX_COMPILER_LAUNCHER+set}" ]; then
  options+=(-DCMAKE_CXX_COMPILER_LAUNCHER="$CMAKE_CXX_COMPILER_LAUNCHER")
elif command -v ccache >/dev/null; then
  options+=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ ! -f "$build_dir/CMakeCache.txt" ]; then
  cmake -S . -B "$build_dir" "${generator[@]}" "${options[@]}"
else
  cmake -S . -B "$build_dir" "${options[@]}" >/dev/null
fi
cmake --build "$build_dir" -j "$(nproc)" "${target[@]}"
