#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite through CTest.
#   --sanitize   run it on the ASan+UBSan build (build-asan/)
#   -L LABEL / -R REGEX are passed to ctest
set -euo pipefail
cd "$(dirname "$0")/.."

build_args=()
ctest_args=()
build_dir=build
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize) build_args+=(--sanitize); build_dir=build-asan ;;
    -L|-R|-E) ctest_args+=("$1" "$2"); shift ;;
    *) echo "test.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done

bash scripts/install-deps.sh
bash scripts/build.sh "${build_args[@]}"
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)" --timeout 1500 "${ctest_args[@]}"
