#!/usr/bin/env bash
# Makes the Debian package geoalign_<version>_<arch>.deb with CPack (DEB
# generator; the Depends line from dpkg-shlibdeps, plus colmap) and prints the
# path of the .deb on its last line.
#   --build-dir D   the build to package (default build/): reused when it is
#                   configured (an incremental build, whatever its options),
#                   else made by scripts/build.sh
#   --out D         where the .deb goes (default BUILD_DIR/package)
# Install it with: apt-get install ./geoalign_<version>_<arch>.deb
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=build
out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) build_dir="$2"; shift ;;
    --out) out="$2"; shift ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "package.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
[ -n "$out" ] || out="$build_dir/package"
command -v dpkg-shlibdeps >/dev/null ||
  { echo "package.sh: dpkg-shlibdeps missing (dpkg-dev: scripts/install-deps.sh)" >&2; exit 2; }

if [ -f "$build_dir/CMakeCache.txt" ]; then
  build_type=$(sed -n 's/^CMAKE_BUILD_TYPE:[A-Z]*=//p' "$build_dir/CMakeCache.txt")
  [ "$build_type" = "Release" ] || echo "package.sh: warning: $build_dir is a $build_type build" >&2
  cmake -S . -B "$build_dir" >/dev/null  # picks up new install rules; keeps the options
  cmake --build "$build_dir" -j "$(nproc)"
else
  bash scripts/build.sh --build-dir "$build_dir"
fi

mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -f "$out"/geoalign_*.deb
(cd "$build_dir" && cpack -G DEB -B "$out" >"$out/cpack.log" 2>&1) ||
  { cat "$out/cpack.log" >&2; echo "package.sh: cpack failed (log: $out/cpack.log)" >&2; exit 1; }
rm -rf "$out/_CPack_Packages"
deb=$(ls "$out"/geoalign_*.deb)
echo "package.sh: $(du -h "$deb" | cut -f1) $(basename "$deb")"
dpkg-deb -f "$deb" Depends | sed 's/^/package.sh: Depends: /'
echo "$deb"
