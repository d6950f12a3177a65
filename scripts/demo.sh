#!/usr/bin/env bash
# Installs what is missing, builds, and runs the pipeline on the project's own
# synthetic sample, leaving everything under demo-output/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
out=demo-output
mkdir -p "$out"
bin=build/geoalign
step() {
  local name="$1"; shift
  echo "== $name: $*"
  set +e
  "$@"
  local code=$?
  set -e
  if [ $code -ne 0 ]; then
    echo "== $name stopped with exit code $code (see the error line above)"
    exit $code
  fi
}
step synth "$bin" synth --preset demo --out "$out/survey"
step run "$bin" run --images "$out/survey/images" --satellite "$out/survey/satellite.tif" --out "$out/ws"
echo "== report: $out/ws/outputs/report.html"
