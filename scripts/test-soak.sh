#!/usr/bin/env bash
# The suite's reliability: runs the tests of the current build N times (all of them, or those of
# a label or a name pattern), optionally beside K CPU hogs, and prints every test that failed at
# least once with its count, then each run's time. Never part of the test command (docs/operations.md).
#
#   scripts/test-soak.sh N [--hogs K] [-L LABEL] [-R REGEX] [--build DIR] [--jobs J] [--keep-logs DIR]
#
# LABEL and REGEX are ctest's (regular expressions; labels: dds, system, swap, bridge, replay,
# trust, security, multihost, container). Exit 0 when every run passed, 1 when any test failed,
# 2 on bad input.
set -euo pipefail
cd "$(dirname "$0")/.."

usage() { sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//' >&2; }
die() { echo "test-soak: error: $*" >&2; exit 2; }

[ $# -ge 1 ] || { usage; exit 2; }
runs=$1; shift
[[ $runs =~ ^[1-9][0-9]*$ ]] || die "N must be a positive whole number of runs, got '$runs'"
hogs=0 build=build jobs=$(nproc) logs=""
select=()
while [ $# -gt 0 ]; do
  case $1 in
    --hogs) hogs=${2:-}; [[ $hogs =~ ^[0-9]+$ ]] || die "--hogs needs a whole number, got '${2:-}'"; shift 2 ;;
    -L) [ -n "${2:-}" ] || die "-L needs a label"; select+=(-L "$2"); shift 2 ;;
    -R) [ -n "${2:-}" ] || die "-R needs a pattern"; select+=(-R "$2"); shift 2 ;;
    --build) build=${2:-}; shift 2 ;;
    --jobs) jobs=${2:-}; [[ $jobs =~ ^[1-9][0-9]*$ ]] || die "--jobs needs a positive number, got '${2:-}'"; shift 2 ;;
    --keep-logs) logs=${2:-}; [ -n "$logs" ] || die "--keep-logs needs a folder"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown argument '$1'" ;;
  esac
done
[ -f "$build/CTestTestfile.cmake" ] || die "--build $build holds no configured build (run scripts/test.sh first)"

work=$(mktemp -d)
[ -n "$logs" ] && mkdir -p "$logs"
hog_pids=()
cleanup() {
  for p in "${hog_pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
for ((h = 0; h < hogs; h++)); do
  (trap - INT TERM; while :; do :; done) &
  hog_pids+=($!)
done

failed_file="$build/Testing/Temporary/LastTestsFailed.log"
declare -A fails=()
times=() counts=() bad_runs=0
for ((i = 1; i <= runs; i++)); do
  rm -f "$failed_file"
  log="$work/run-$i.log"
  start=$(date +%s.%N)
  rc=0
  ctest --test-dir "$build" --output-on-failure -j "$jobs" --timeout 600 "${select[@]}" >"$log" 2>&1 || rc=$?
  secs=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.0f", b - a }')
  total=$(sed -n 's/.*tests passed, [0-9]* tests failed out of \([0-9]*\).*/\1/p' "$log" | tail -1)
  [ -n "$total" ] || die "run $i: ctest printed no summary (see its output: rc $rc)$(tail -5 "$log" | sed 's/^/\n  /')"
  n=0
  if [ -f "$failed_file" ]; then
    while IFS=: read -r _ name; do
      [ -n "$name" ] || continue
      fails[$name]=$(( ${fails[$name]:-0} + 1 ))
      n=$((n + 1))
    done <"$failed_file"
  fi
  [ "$rc" -eq 0 ] || [ "$n" -gt 0 ] || die "run $i: ctest exited $rc without naming a failed test"
  [ "$n" -eq 0 ] || bad_runs=$((bad_runs + 1))
  [ -n "$logs" ] && cp "$log" "$logs/run-$i.log"
  times+=("$secs") counts+=("$n")
  printf 'test-soak: run %d/%d: %d of %s tests failed, %s s\n' "$i" "$runs" "$n" "$total" "$secs"
done

echo
printf 'test-soak: %d runs of %s tests (%s), %d CPU hogs beside\n' "$runs" "$total" \
  "$([ ${#select[@]} -gt 0 ] && echo "${select[*]}" || echo "the whole suite")" "$hogs"
if [ ${#fails[@]} -eq 0 ]; then
  echo "no test failed"
else
  printf '%-8s %s\n' "failures" "test"
  for name in "${!fails[@]}"; do printf '%-8s %s\n' "${fails[$name]}/$runs" "$name"; done | sort -t/ -k1,1nr
fi
echo
printf '%-5s %-8s %s\n' "run" "seconds" "failed"
for ((i = 0; i < runs; i++)); do printf '%-5d %-8s %s\n' $((i + 1)) "${times[$i]}" "${counts[$i]}"; done
sorted=$(printf '%s\n' "${times[@]}" | sort -n)
printf 'run time: median %s s, max %s s\n' "$(echo "$sorted" | awk '{ a[NR] = $1 } END { print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2 }')" \
  "$(echo "$sorted" | tail -1)"
[ "$bad_runs" -eq 0 ]
