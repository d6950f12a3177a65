#!/usr/bin/env bash
# Checks that the Debian package installs and works on this machine: installs
# it with apt-get (its Depends must resolve), runs the installed
# /usr/bin/geoalign from an empty folder (--help, synth --preset test with the
# installed preset, --version), then removes the package again if it was not
# installed before (dpkg -r geoalign), so that the machine is left as it was.
#   scripts/package-check.sh [DEB]   default: build/package/geoalign_*.deb
set -euo pipefail
cd "$(dirname "$0")/.."

deb="${1:-}"
if [ -z "$deb" ]; then
  deb=$(ls build/package/geoalign_*.deb 2>/dev/null | tail -1 || true)
fi
[ -f "$deb" ] || { echo "package-check: no .deb (run scripts/package.sh first)" >&2; exit 2; }
deb=$(cd "$(dirname "$deb")" && pwd)/$(basename "$deb")
version=$(dpkg-deb -f "$deb" Version)

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
was_installed=0
dpkg-query -W -f='${db:Status-Status}' geoalign 2>/dev/null | grep -q '^installed$' && was_installed=1
work=$(mktemp -d)
cleanup() {
  rm -rf "$work"
  if [ $was_installed -eq 0 ]; then
    $SUDO dpkg -r geoalign >/dev/null && echo "package-check: removed the package again (dpkg -r geoalign)"
  fi
}
trap cleanup EXIT
fail() { echo "package-check: FAILED: $*" >&2; exit 1; }

echo "package-check: installing $(basename "$deb")"
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "$deb" \
  > "$work/apt.log" 2>&1 || { cat "$work/apt.log" >&2; fail "apt-get install"; }
bin=/usr/bin/geoalign
[ -x "$bin" ] || fail "no $bin"
for preset in test demo; do
  [ -f /usr/share/geoalign/presets/$preset.json ] || fail "no /usr/share/geoalign/presets/$preset.json"
done
[ -f /usr/share/doc/geoalign/README.md ] || fail "no /usr/share/doc/geoalign/README.md"

# From an empty folder: nothing of the source tree may be found by accident.
mkdir "$work/empty"
cd "$work/empty"
"$bin" --help > "$work/help.txt" || fail "geoalign --help exited $?"
grep -q synth "$work/help.txt" || fail "geoalign --help does not list synth"
"$bin" synth --preset test --out survey > "$work/synth.log" 2>&1 ||
  { cat "$work/synth.log" >&2; fail "geoalign synth --preset test (the installed preset)"; }
n_images=$(find survey/images -name '*.jpg' -o -name '*.JPG' | wc -l)
[ "$n_images" -gt 0 ] || fail "synth wrote no images"
for f in survey/satellite.tif survey/dem.tif survey/truth.json; do
  [ -s "$f" ] || fail "synth wrote no $f"
done
printed=$("$bin" --version) || fail "geoalign --version exited $?"
[ "$printed" = "geoalign $version" ] || fail "geoalign --version printed '$printed', the package is $version"
echo "package-check: ok: $(basename "$deb") installs; $bin synth --preset test wrote $n_images photos," \
     "satellite.tif, dem.tif, truth.json; --version: $printed"
