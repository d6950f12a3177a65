#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite through CTest,
# then the house-style check (scripts/lint.sh) and the Debian package check
# (scripts/package.sh, scripts/package-check.sh). Any failure fails the command;
# every step runs, and a summary names the failed ones.
#   --sanitize     run it on the ASan+UBSan build (build-asan/; no package check)
#   --no-lint      skip scripts/lint.sh
#   --lint-all     clang-tidy the tests and benches too (by default only the
#                  library and app sources: ~14 min of clang-tidy on 2 cores for
#                  everything, ~10 for the non-test half; clang-format checks all)
#   --no-package   skip the package and its install check
#   --no-fuzz      skip the fuzz smoke (scripts/fuzz.sh --smoke: each libFuzzer
#                  target 5 s under ASan+UBSan, when clang++ is installed; ~30 s
#                  with a warm ccache, a few minutes to compile the first time)
#   -L LABEL / -R REGEX / -E REGEX are passed to ctest
# CI (CI=true) builds with warnings as errors (scripts/build.sh).
set -euo pipefail
cd "$(dirname "$0")/.."

build_args=()
ctest_args=()
build_dir=build
lint=1
lint_args=(--no-tests)
package=1
fuzz=1
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize) build_args+=(--sanitize); build_dir=build-asan; package=0 ;;
    --no-lint) lint=0 ;;
    --lint-all) lint_args=() ;;
    --no-package) package=0 ;;
    --no-fuzz) fuzz=0 ;;
    -L|-R|-E) ctest_args+=("$1" "$2"); shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "test.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done

bash scripts/install-deps.sh
bash scripts/build.sh "${build_args[@]}"

# The Slurm tests (BatchSlurm.*) submit real jobs: when Slurm is installed and
# no cluster answers, start the one-node one (scripts/slurm-local.sh, as root)
# for the run and stop it after. Without one they skip.
slurm_started=0
slurm_sudo=""
[ "$(id -u)" -eq 0 ] || slurm_sudo="sudo -n"
if [ -x /usr/sbin/slurmctld ] && ! sinfo -h >/dev/null 2>&1; then
  if $slurm_sudo bash scripts/slurm-local.sh start; then
    slurm_started=1
  else
    echo "test.sh: could not start the local Slurm cluster; the Slurm tests will skip" >&2
  fi
fi

failed=()
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)" --timeout 1500 "${ctest_args[@]}" ||
  failed+=(ctest)
if [ $slurm_started -eq 1 ]; then $slurm_sudo bash scripts/slurm-local.sh stop || true; fi
if [ $fuzz -eq 1 ] && command -v clang++ >/dev/null; then
  bash scripts/fuzz.sh --smoke || failed+=(fuzz)
fi
if [ $lint -eq 1 ]; then
  bash scripts/lint.sh "${lint_args[@]}" "$build_dir" || failed+=(lint)
fi
if [ $package -eq 1 ]; then
  if deb=$(bash scripts/package.sh --build-dir "$build_dir" | tail -1); then
    bash scripts/package-check.sh "$deb" || failed+=(package-check)
  else
    failed+=(package)
  fi
fi
if [ ${#failed[@]} -gt 0 ]; then
  echo "test.sh: FAILED: ${failed[*]}" >&2
  exit 1
fi
echo "test.sh: all passed"
