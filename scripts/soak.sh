#!/usr/bin/env bash
# Soak: the realtime system at a fixed wall-clock period for a while, then a report.
#   scripts/soak.sh [--duration S (600)] [--period S (0.001)] [--bin DIR] [--domain N (77)]
#                   [--system FILE] [--profiles XML] [--logs DIR] [--sample S (1)]
# Reports: deadline misses (plant: commands that missed their period; blender: degraded blends
# and reader deadline misses), loop latency percentiles (PlantState k -> Command k at an observer
# participant, tsmpc_sec_probe latency), VmHWM (peak RSS) and VmRSS of every process at the start
# and the end of the run (/proc/PID/status), CPU % of one core per process over the run
# (/proc/PID/stat), the machine's steal time over the run (/proc/stat: a vCPU of ours had work
# and the hypervisor ran something else), and recorder completeness (published vs stored per
# topic). Not a unit test: run it by hand (docs/operations.md, "Soak").
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
duration=600 period=0.001 bin="" domain=77 system="$here/deploy/config/paper-step.yaml"
profiles="" logs="" sample=1
while [[ $# -gt 0 ]]; do
  case $1 in
    --duration) duration=$2; shift 2 ;;
    --period) period=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    --system) system=$2; shift 2 ;;
    --profiles) profiles=$2; shift 2 ;;
    --logs) logs=$2; shift 2 ;;
    --sample) sample=$2; shift 2 ;;
    -h|--help) sed -n 2,9p "$0"; exit 0 ;;
    *) echo "soak: unknown option $1" >&2; exit 2 ;;
  esac
done
if [[ -z $bin ]]; then
  for d in "$here/build/bin" "$here/build-sec/bin" "$here/build-dds/bin"; do
    [[ -x $d/tsmpc-plant ]] && { bin=$d; break; }
  done
fi
[[ -n $bin && -x $bin/tsmpc-plant ]] || { echo "soak: no tsmpc binaries (build first, or --bin DIR)" >&2; exit 2; }
probe=""
for p in "$bin/tsmpc_sec_probe" "$bin/../tests/security/tsmpc_sec_probe"; do [[ -x $p ]] && { probe=$p; break; }; done
[[ -n $logs ]] || logs=$(mktemp -d /tmp/tsmpc-soak.XXXXXX)
mkdir -p "$logs"
db="$logs/soak.db"
# The regions: the model's vertices, as tsmpc-launch expands deploy/compose.yaml's per-region worker.
regions=$(cd "$here" && TSMPC_SYSTEM="$(realpath "$system")" "$bin/tsmpc-launch" config --services | grep -c '^mpc-oa[0-9]*$') ||
  { echo "soak: cannot read the model of '$system' (tsmpc-launch config above)" >&2; exit 2; }
workers=()
for ((r = 1; r <= regions; r++)); do workers+=("mpc-worker-$r"); done
steps=$(awk -v d="$duration" -v p="$period" 'BEGIN { printf "%d", d / p }')
[[ -n $profiles ]] && export FASTRTPS_DEFAULT_PROFILES_FILE=$profiles
run_id="soak-$(date -u +%Y%m%dT%H%M%S)-$$"

declare -A pid
cleanup() {
  for n in "${!pid[@]}"; do kill -TERM "${pid[$n]}" 2>/dev/null || true; done
  for n in "${!pid[@]}"; do wait "${pid[$n]}" 2>/dev/null || true; done
}
trap cleanup EXIT INT TERM
common=(--domain "$domain" --mode realtime --period "$period" --startup-timeout 60)
start() { local n=$1; shift; "$@" >"$logs/$n.log" 2>&1 & pid[$n]=$!; }
start recorder "$bin/tsmpc-recorder" "${common[@]}" --system "$system" --db "$db"
start estimator "$bin/tsmpc-estimator" "${common[@]}" --system "$system"
for ((r = 1; r <= regions; r++)); do start "mpc-worker-$r" "$bin/tsmpc-mpc-worker" "${common[@]}" --system "$system" --region "$r"; done
start blender "$bin/tsmpc-blender" "${common[@]}" --system "$system"
[[ -n $probe ]] && start latency "$probe" latency "$domain" "$((${duration%.*} + 120))" "$period"
start plant "$bin/tsmpc-plant" "${common[@]}" --system "$system" --steps "$steps" --run-id "$run_id"
echo "soak: $steps steps at $period s (~$duration s), domain $domain, logs $logs"

# Memory: first sample once the run has started (the recorder holds the run), last before exit.
declare -A hwm0 rss0 hwm1 rss1 cpu0 cpu1
status_kb() { awk -v k="$2:" '$1 == k { print $2 }' "/proc/$1/status" 2>/dev/null || true; }
# CPU seconds so far (utime + stime of every thread; the fields after the parenthesised comm).
cpu_s() { sed 's/.*) //' "/proc/$1/stat" 2>/dev/null | awk -v hz="$(getconf CLK_TCK)" '{ printf "%.2f", ($12 + $13) / hz }' || true; }
t0="" t1= steal0="" steal1=""
steal_s() { awk -v hz="$(getconf CLK_TCK)" '$1 == "cpu" { printf "%.2f", $9 / hz }' /proc/stat; }
started=0
while kill -0 "${pid[plant]}" 2>/dev/null; do
  if [[ $started == 0 ]] && [[ -f $db ]] && [[ $(sqlite3 "$db" "select count(*) from plant_state where run_id='$run_id'" 2>/dev/null || echo 0) -gt 0 ]]; then
    started=1
  fi
  for n in "${!pid[@]}"; do
    [[ $n == latency ]] && continue
    h=$(status_kb "${pid[$n]}" VmHWM); r=$(status_kb "${pid[$n]}" VmRSS)
    [[ -n $h ]] || continue
    c=$(cpu_s "${pid[$n]}")
    if [[ $started == 1 && -z ${hwm0[$n]:-} ]]; then hwm0[$n]=$h; rss0[$n]=$r; cpu0[$n]=$c; t0=${t0:-$(date +%s.%N)}; fi
    hwm1[$n]=$h; rss1[$n]=$r; cpu1[$n]=$c
  done
  [[ $started == 1 && -z $steal0 ]] && steal0=$(steal_s)
  [[ $started == 1 ]] && { t1=$(date +%s.%N); steal1=$(steal_s); }
  sleep "$sample"
done
plant_rc=0; wait "${pid[plant]}" || plant_rc=$?
for n in recorder estimator blender "${workers[@]}"; do
  wait "${pid[$n]}" 2>/dev/null || true
done
[[ -n ${pid[latency]:-} ]] && { kill -TERM "${pid[latency]}" 2>/dev/null || true; wait "${pid[latency]}" 2>/dev/null || true; }
trap - EXIT INT TERM

q() { sqlite3 "$db" "$1" 2>/dev/null || echo "?"; }
num() { grep -o "$2" "$logs/$1.log" | tail -1 | grep -o '[0-9]\+' | head -1 || true; }
echo
echo "== soak report: run $run_id (plant exit $plant_rc) =="
grep -o 'ended after.*' "$logs/plant.log" | tail -1 | sed 's/^/plant: /' || true
grep -o 'stopping: .*' "$logs/blender.log" | tail -1 | sed 's/^/blender: /' || true
if [[ -n $steal0 && -n $t0 && -n $t1 ]]; then
  awk -v a="$steal0" -v b="$steal1" -v t0="$t0" -v t1="$t1" -v n="$(nproc)" \
    'BEGIN { if (t1 > t0) printf "steal: %.2f %% of the %d CPUs over the run (%.1f s)\n", 100 * (b - a) / ((t1 - t0) * n), n, b - a }'
fi
echo "deadline_miss events recorded: $(q "select count(*) from events where run_id='$run_id' and kind='deadline_miss'")"
[[ -f $logs/latency.log ]] && grep -o 'latency .*' "$logs/latency.log" | sed 's/^/loop /' || echo "loop latency: (no tsmpc_sec_probe found)"
echo
# CPU %: of one core, between the first and the last sample of the run (the latency observer,
# when present, is not counted: it is the soak's, not the system's).
cpu_pct() {
  [[ -n ${cpu0[$1]:-} && -n ${cpu1[$1]:-} && -n $t0 && -n $t1 ]] || { echo "?"; return; }
  awk -v a="${cpu0[$1]}" -v b="${cpu1[$1]}" -v t0="$t0" -v t1="$t1" 'BEGIN { if (t1 > t0) printf "%.0f", 100 * (b - a) / (t1 - t0); else print "?" }'
}
printf '%-14s %12s %12s %12s %12s %8s\n' process "HWM0 kB" "HWM1 kB" "RSS0 kB" "RSS1 kB" "CPU %"
for n in plant estimator "${workers[@]}" blender recorder; do
  printf '%-14s %12s %12s %12s %12s %8s\n' "$n" "${hwm0[$n]:-?}" "${hwm1[$n]:-?}" "${rss0[$n]:-?}" "${rss1[$n]:-?}" "$(cpu_pct "$n")"
done
echo
pub_state=$(grep -o 'ended after [0-9]*' "$logs/plant.log" | grep -o '[0-9]*$' || echo "?")
pub_mem=$(num estimator 'stopping: [0-9]* memberships')
pub_loc=0
for n in "${workers[@]}"; do n_r=$(num "$n" 'stopping: [0-9]* local'); pub_loc=$((pub_loc + ${n_r:-0})); done
pub_cmd=$(num blender 'stopping: [0-9]* commands')
printf '%-14s %10s %10s\n' topic published stored
printf '%-14s %10s %10s\n' plant_state "$pub_state" "$(q "select count(*) from plant_state where run_id='$run_id'")"
printf '%-14s %10s %10s\n' membership "$pub_mem" "$(q "select count(*) from membership where run_id='$run_id'")"
printf '%-14s %10s %10s\n' local_control "$pub_loc" "$(q "select count(*) from local_control where run_id='$run_id'")"
printf '%-14s %10s %10s\n' command "$pub_cmd" "$(q "select count(*) from command where run_id='$run_id'")"
echo "run complete flag: $(q "select complete from runs where run_id='$run_id'")"
echo "logs and database: $logs"
exit "$plant_rc"
