#!/usr/bin/env bash
# Fuzzes the readers of outside bytes with libFuzzer under ASan+UBSan (Debian's
# clang): the PLY readers (core/ply_io), nadir.json (core/nadir_view), photo
# metadata (reconstruct/exif, exiv2), the COLMAP model files (cameras, images,
# points3D, .bin and .txt), the other workspace JSON files (level.json,
# REG.json, georef.json, reconstruct.json's GPS prior) and the images handed to
# decoders (core/image_header's size check, then the photo and query readers:
# render/image_io on libpng, libjpeg and libtiff, register/query_image on
# OpenCV's). Targets are tests/fuzz/*_fuzz.cc, seeds tests/fuzz/corpus/NAME/.
#   scripts/fuzz.sh [SECONDS]   run each target for SECONDS (default 60)
#   --target NAME               one target only (ply, nadir_json, exif,
#                               colmap_model, workspace_json, image)
#   --smoke                     each target for 5 s (what scripts/test.sh runs)
# New inputs go to build-fuzz/corpus/NAME (the seed corpus is not touched); a
# crash is written to build-fuzz/crash-NAME-* and the script exits 1: fix it
# and keep the input in tests/fuzz/corpus/NAME/ as a regression seed.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60
only=""
while [ $# -gt 0 ]; do
  case "$1" in
    --target) only="$2"; shift ;;
    --smoke) seconds=5 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) seconds="$1" ;;
  esac
  shift
done
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found" >&2; exit 2; }
out=build-fuzz
cxx=clang++
command -v ccache >/dev/null && cxx="ccache clang++"
mkdir -p "$out"
flags=(-std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -I. -isystem /usr/include/eigen3)
# The readers and what they need of core/ (no other library).
json="core/json_io.cc core/transforms.cc core/file_util.cc core/error.cc core/log.cc"
declare -A sources=(
  [ply]="core/ply_io.cc core/huge_pages.cc core/cancel.cc core/parallel.cc core/file_util.cc core/error.cc"
  [nadir_json]="core/nadir_view.cc $json"
  [exif]="reconstruct/exif.cc core/log.cc core/error.cc"
  [colmap_model]="reconstruct/colmap_model.cc core/camera.cc core/transforms.cc core/file_util.cc core/error.cc"
  [workspace_json]="reconstruct/workspace.cc reconstruct/colmap_model.cc reconstruct/gps_prior.cc
    georef/georef.cc georef/crs.cc georef/gdal_util.cc georef/raster.cc georef/dem.cc
    georef/geodesy.cc georef/dem_tilt.cc georef/nadir_spread.cc core/camera.cc core/umeyama.cc
    core/ply_io.cc core/huge_pages.cc core/cancel.cc core/parallel.cc core/nadir_view.cc $json"
  [image]="core/image_header.cc render/image_io.cc register/query_image.cc register/image_util.cc
    core/transforms.cc core/file_util.cc core/error.cc"
)
declare -A libs=(
  [exif]="-lexiv2"
  [workspace_json]="-lgdal -lGeographicLib -lceres -lglog"
  [image]="-lopencv_imgcodecs -lopencv_imgproc -lopencv_core -lpng16 -ljpeg -ltiff"
)
status=0
for name in ply nadir_json exif colmap_model workspace_json image; do
  [ -n "$only" ] && [ "$only" != "$name" ] && continue
  # shellcheck disable=SC2086
  # One object per source, through ccache when it is there (a rerun compiles
  # only what changed), then the link.
  objects=()
  for src in "tests/fuzz/${name}_fuzz.cc" ${sources[$name]}; do
    obj="$out/obj/${src//\//_}.o"
    mkdir -p "$out/obj"
    $cxx "${flags[@]}" $(pkg-config --cflags gdal opencv4 2>/dev/null) -c "$src" -o "$obj"
    objects+=("$obj")
  done
  # shellcheck disable=SC2086
  clang++ "${flags[@]}" "${objects[@]}" ${libs[$name]:-} -o "$out/${name}_fuzz"
  mkdir -p "$out/corpus/$name"
  echo "fuzz.sh: $name for ${seconds} s"
  if ! "$out/${name}_fuzz" -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=65536 \
      -artifact_prefix="$out/crash-$name-" -print_final_stats=1 \
      "$out/corpus/$name" "tests/fuzz/corpus/$name" 2>"$out/$name.log"; then
    echo "fuzz.sh: $name FAILED (see $out/$name.log)" >&2
    status=1
  fi
  grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$out/$name.log" | sed "s/^/  $name /"
done
exit $status
