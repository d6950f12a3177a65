#!/usr/bin/env bash
# The house-style check: clang-format (the repo's .clang-format) and clang-tidy
# (the repo's .clang-tidy) over the project's sources. One line per finding;
# exits 1 when there is any finding, 2 on a usage or setup error.
#   scripts/lint.sh [BUILD_DIR]   clang-tidy reads BUILD_DIR/compile_commands.json
#                                 (default build/; scripts/build.sh writes it)
#   --format-only / --tidy-only   run one of the two
#   --no-tests                    clang-tidy skips tests/ and bench/ (clang-format never does)
#   --since REF                   clang-tidy only the .cc files changed since git REF (e.g.
#                                 origin/main) and those that include a changed header
#   --jobs N                      clang-tidy processes in parallel (default 2)
#   --verbose                     also print each clang-format violation (file:line:col)
# LINT_LOG_DIR=D keeps clang-tidy's full output (one log per file) in D.
# Fix the format with: clang-format -i FILE (the lead formats the tree in one pass).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

build_dir=build
run_format=1
run_tidy=1
tidy_tests=1
jobs=2
verbose=0
since=""
while [ $# -gt 0 ]; do
  case "$1" in
    --format-only) run_tidy=0 ;;
    --tidy-only) run_format=0 ;;
    --no-tests) tidy_tests=0 ;;
    --since) since="$2"; shift ;;
    --jobs) jobs="$2"; shift ;;
    --verbose) verbose=1 ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    -*) echo "lint.sh: unknown option $1" >&2; exit 2 ;;
    *) build_dir="$1" ;;
  esac
  shift
done

# The project's folders (design.md); build folders are never inside them.
FOLDERS=(core reconstruct render register georef locate merge synth pipeline app tests bench)
existing=()
for d in "${FOLDERS[@]}"; do [ -d "$d" ] && existing+=("$d"); done

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
findings=0

if [ $run_format -eq 1 ]; then
  command -v clang-format >/dev/null || { echo "lint.sh: clang-format missing (scripts/install-deps.sh)" >&2; exit 2; }
  start=$(date +%s)
  find "${existing[@]}" -type f \( -name '*.cc' -o -name '*.h' \) | sort > "$tmp/format_files"
  # clang-format prints file:line:col: error: ... [-Wclang-format-violations]
  # and two lines of context per violation; keep the first line only. One
  # process (a few seconds for the tree): parallel ones would interleave lines.
  xargs clang-format --style=file --dry-run --Werror < "$tmp/format_files" 2> "$tmp/format.out" || true
  grep -E '\[-Wclang-format-violations\]$' "$tmp/format.out" | sed "s|^$root/||" > "$tmp/format.lines" || true
  n_files=0
  while read -r count file; do
    echo "$file: not clang-formatted ($count places) [clang-format]"
    n_files=$((n_files + 1))
  done < <(cut -d: -f1 "$tmp/format.lines" | sort | uniq -c)
  [ $verbose -eq 1 ] && cat "$tmp/format.lines"
  echo "lint: clang-format: $n_files of $(wc -l < "$tmp/format_files") files need formatting" \
       "($(wc -l < "$tmp/format.lines") places, $(( $(date +%s) - start )) s)" >&2
  findings=$((findings + n_files))
fi

if [ $run_tidy -eq 1 ]; then
  command -v clang-tidy >/dev/null || { echo "lint.sh: clang-tidy missing (scripts/install-deps.sh)" >&2; exit 2; }
  db="$build_dir/compile_commands.json"
  [ -f "$db" ] || { echo "lint.sh: no $db: configure a build first (scripts/build.sh)" >&2; exit 2; }
  start=$(date +%s)
  # The project's translation units in the compilation database, relative to the root.
  tidy_folders=(core reconstruct render register georef locate merge synth pipeline app)
  [ $tidy_tests -eq 1 ] && tidy_folders+=(tests bench)
  folder_re=$(IFS='|'; echo "${tidy_folders[*]}")
  grep -oE '"file": *"[^"]+"' "$db" | sed -E 's/"file": *"([^"]+)"/\1/' | sed "s|^$root/||" |
    grep -E "^($folder_re)/.*\.cc$" | sort -u > "$tmp/tidy_files" || true
  [ -s "$tmp/tidy_files" ] || { echo "lint.sh: no project sources in $db" >&2; exit 2; }
  if [ -n "$since" ]; then
    git diff --name-only "$since" -- '*.cc' '*.h' > "$tmp/changed"
    # the changed files and every file that includes a changed header
    { grep '\.cc$' "$tmp/changed" || true
      grep '\.h$' "$tmp/changed" | while read -r h; do
        xargs grep -lF "#include \"$h\"" < "$tmp/tidy_files" || true
      done || true; } | sort -u > "$tmp/wanted"
    grep -xFf "$tmp/wanted" "$tmp/tidy_files" > "$tmp/tidy_files.since" || true
    mv "$tmp/tidy_files.since" "$tmp/tidy_files"
    if [ ! -s "$tmp/tidy_files" ]; then
      echo "lint: clang-tidy: no source changed since $since" >&2
      n_tidy=0
      run_tidy=0
    fi
  fi
fi
if [ $run_tidy -eq 1 ]; then
  # Headers of the project only (the .clang-tidy regex, anchored at this checkout).
  header_filter="^$root/(core|reconstruct|render|register|georef|locate|merge|synth|pipeline|app|tests|bench)/.*\\.h$"
  mkdir -p "$tmp/tidy"
  # One clang-tidy per file, $jobs at a time; each writes its own log.
  xargs -P "$jobs" -I{} sh -c 'clang-tidy -p "$1" --quiet --header-filter="$2" "$3" > "$4/$(echo "$3" | tr / _).log" 2>&1 || true' \
    _ "$build_dir" "$header_filter" {} "$tmp/tidy" < "$tmp/tidy_files"
  # file:line:col: warning: message [check]; a header seen from several files
  # counts once. A function-size finding gets the size from its note.
  cat "$tmp/tidy"/*.log | awk '
    /^[^ ]+:[0-9]+:[0-9]+: (warning|error): .*\[[^]]+\]$/ { flush(); pending = $0; next }
    pending != "" && / note: [0-9]+ lines including whitespace and comments/ {
      match($0, /[0-9]+ lines including/); size = substr($0, RSTART, RLENGTH - 16); next }
    function flush() {
      if (pending == "") return
      if (size != "") sub(/ \[readability-function-size\]$/, " (" size " lines) [readability-function-size]", pending)
      print pending; pending = ""; size = ""
    }
    END { flush() }' | sed "s|^$root/||" | sort -u > "$tmp/tidy.lines" || true
  [ -n "${LINT_LOG_DIR:-}" ] && mkdir -p "$LINT_LOG_DIR" && cp "$tmp/tidy"/*.log "$LINT_LOG_DIR"/
  cat "$tmp/tidy.lines"
  n_tidy=$(wc -l < "$tmp/tidy.lines")
  echo "lint: clang-tidy: $n_tidy findings in $(wc -l < "$tmp/tidy_files") files ($(( $(date +%s) - start )) s, $jobs jobs)" >&2
  if [ "$n_tidy" -gt 0 ]; then
    sed -E 's/.*\[([^]]+)\]$/\1/' "$tmp/tidy.lines" | sort | uniq -c | sort -rn | sed 's/^/lint:   /' >&2
  fi
  findings=$((findings + n_tidy))
fi

if [ $findings -gt 0 ]; then
  echo "lint: $findings findings" >&2
  exit 1
fi
echo "lint: clean" >&2
