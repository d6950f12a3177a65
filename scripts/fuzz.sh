#!/usr/bin/env bash
# Fuzzes the readers of outside bytes with libFuzzer under ASan+UBSan (Debian's
# clang): the PLY readers (core/ply_io) and the nadir.json reader
# (core/nadir_view). Targets are tests/fuzz/*_fuzz.cc, seeds tests/fuzz/corpus/NAME/.
#   scripts/fuzz.sh [SECONDS]   run each target for SECONDS (default 60)
#   --target NAME               one target only (ply, nadir_json)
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
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) seconds="$1" ;;
  esac
  shift
done
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found" >&2; exit 2; }
out=build-fuzz
mkdir -p "$out"
flags=(-std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -I. -isystem /usr/include/eigen3)
# The readers and what they need of core/ (no other library).
declare -A sources=(
  [ply]="core/ply_io.cc core/file_util.cc core/error.cc"
  [nadir_json]="core/nadir_view.cc core/json_io.cc core/transforms.cc core/file_util.cc core/error.cc"
)
status=0
for name in ply nadir_json; do
  [ -n "$only" ] && [ "$only" != "$name" ] && continue
  # shellcheck disable=SC2086
  clang++ "${flags[@]}" "tests/fuzz/${name}_fuzz.cc" ${sources[$name]} -o "$out/${name}_fuzz"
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
