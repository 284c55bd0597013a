#!/usr/bin/env bash
# The realtime loop across three network namespaces (plant + estimator in A, the four workers in
# B, blender + recorder in C, veths through a bridge namespace, UDPv4 only, as the Multihost
# tests) with A's traffic impaired by scripts/impair.sh: for each one-way delay (20 % uniform
# jitter) and loss of the grid, one run at --period. Per run: the impairment measured before the
# run (tsmpc-impair probe, 1000 datagrams A -> B) and what tsmpc-impair did during it; missed
# periods and late commands (plant events), degraded commands (blender), the indexes of the true
# outputs (tsmpc-analyze report: RT, ST, OV, SE, CEE of theta, the slowest channel), the largest
# |y - y_des| over the last 100 steps, state-to-command latency p50/p99 (command k's source
# time less state k's, one clock), and the recording's completeness (states, commands, the
# actuation check). Writes network.csv, network.md (a table) and missed.png / settling.png
# (against delay, one line per loss) into --out.
#   bench/network.sh [--delays "0 1 2 5"] [--losses "0 1 5 20"] [--period 0.01] [--steps 500]
#                    [--direction egress|both] [--deadline 0.6] [--seed 24] [--out DIR] [--bin DIR]
#                    [--system FILE (deploy/config/paper-step.yaml; its Ts is set to --period)]
#   bench/network.sh --tables-only --out DIR [--losses ...] [--period ...] [--direction ...]
#     rewrites network.md and the PNGs from DIR/network.csv (e.g. after replacing the row of a run
#     that failed to start by the row of its rerun).
# Root needed (network namespaces, NFQUEUE). A benchmark, never a test: the machine is shared,
# so read the numbers next to the load shown.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
tables_only=0 delays="0 1 2 5" losses="0 1 5 20" period=0.01 steps=500 direction=egress deadline=0.6 seed=24
out="$root/runs/network" bin="$root/build/bin" base="$root/deploy/config/paper-step.yaml"
while [ $# -gt 0 ]; do
  case "$1" in
    --delays) delays="${2:?}"; shift 2 ;;
    --losses) losses="${2:?}"; shift 2 ;;
    --period) period="${2:?}"; shift 2 ;;
    --steps) steps="${2:?}"; shift 2 ;;
    --direction) direction="${2:?}"; shift 2 ;;
    --deadline) deadline="${2:?}"; shift 2 ;;
    --seed) seed="${2:?}"; shift 2 ;;
    --out) out="${2:?}"; shift 2 ;;
    --bin) bin="${2:?}"; shift 2 ;;
    --system) base="${2:?}"; shift 2 ;;
    --tables-only) tables_only=1; shift ;;
    *) echo "network: unknown option '$1'" >&2; exit 2 ;;
  esac
done
csv="$out/network.csv"
if [ $tables_only = 0 ]; then
[ -f "$base" ] || { echo "network: --system '$base': no such file" >&2; exit 2; }
[ "$(id -u)" -eq 0 ] || { echo "network: needs root (network namespaces)" >&2; exit 2; }
for p in tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder tsmpc-impair tsmpc-analyze; do
  [ -x "$bin/$p" ] || { echo "network: $bin/$p not built" >&2; exit 2; }
done
[[ "$steps" =~ ^[0-9]+$ ]] && [ "$steps" -ge 200 ] || { echo "network: --steps '$steps' is not an integer >= 200" >&2; exit 2; }
for v in $delays $losses "$period" "$deadline"; do
  [[ "$v" =~ ^[0-9]+(\.[0-9]+)?$ ]] || { echo "network: '$v' is not a non-negative number" >&2; exit 2; }
done
command -v sqlite3 > /dev/null || { echo "network: sqlite3 missing (scripts/install-deps.sh)" >&2; exit 2; }
command -v gnuplot > /dev/null || { echo "network: gnuplot missing (scripts/install-deps.sh)" >&2; exit 2; }
mkdir -p "$out"
export TSMPC_IMPAIR="$bin/tsmpc-impair"

pfx="tsmpc-net-$$"
ns() { echo "$pfx-$1"; }
addr() { case $1 in a) echo 10.77.2.1 ;; b) echo 10.77.2.2 ;; c) echo 10.77.2.3 ;; esac; }
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
  "$root/scripts/impair.sh" lift --netns "$(ns a)" > /dev/null 2>&1 || true
  for h in a b c br; do ip netns del "$(ns $h)" 2> /dev/null || true; done
}
trap cleanup EXIT
ip netns add "$(ns br)"
ip -n "$(ns br)" link add br0 type bridge mcast_snooping 0
ip -n "$(ns br)" link set br0 up
for h in a b c; do
  ip netns add "$(ns $h)"
  ip -n "$(ns br)" link add "v$h" type veth peer name eth0 netns "$(ns $h)"
  ip -n "$(ns br)" link set "v$h" master br0 up
  ip -n "$(ns $h)" addr add "$(addr $h)/24" dev eth0
  ip -n "$(ns $h)" link set eth0 up
  ip -n "$(ns $h)" link set lo up
  ip -n "$(ns $h)" route add 224.0.0.0/4 dev eth0
  cat > "$out/fastdds-$h.xml" << EOF
<?xml version="1.0" encoding="UTF-8" ?>
<dds><profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
<transport_descriptors><transport_descriptor><transport_id>udp</transport_id><type>UDPv4</type>
<interfaceWhiteList><address>$(addr $h)</address></interfaceWhiteList></transport_descriptor></transport_descriptors>
<participant profile_name="net" is_default_profile="true"><rtps><userTransports><transport_id>udp</transport_id></userTransports>
<useBuiltinTransports>false</useBuiltinTransports></rtps></participant></profiles></dds>
EOF
done
system="$out/system.yaml"
sed -e "s/^  Ts: .*/  Ts: $period/" "$base" > "$system"

echo "delay_ms,loss_pct,probe_p50_ms,probe_p99_ms,probe_loss_pct,impair_dropped_pct,impair_hold_p50_ms,impair_hold_p99_ms,missed,missed_pct,late,degraded,degraded_pct,rt_s,st_s,ov_pct,se_rad,cee,tail_err_rad,s2c_p50_ms,s2c_p99_ms,states,commands,actuation_ok,recording,load1" > "$csv"
get() { awk -v k="$1" '$1 == k { print $2 }' "$2"; }
run=0
for d in $delays; do
  for l in $losses; do
    run=$((run + 1))
    tag="d${d}-l${l}"
    db="$out/runs-$tag.db"
    rm -f "$db" "$db-wal" "$db-shm"
    load1=$(cut -d' ' -f1 /proc/loadavg)
    echo "network: run $run: delay $d ms +- 20 %, loss $l % ($direction), period $period s, $steps steps, load $load1 ..." >&2
    impaired=0
    if [ "$d" != 0 ] || [ "$l" != 0 ]; then
      "$root/scripts/impair.sh" apply --netns "$(ns a)" --direction "$direction" --delay-ms "$d" --jitter 0.2 \
        --loss "$l" --seed "$seed" --rt-priority 10 > /dev/null
      impaired=1
    fi
    "$bin/tsmpc-impair" probe --from-netns "$(ns a)" --to-netns "$(ns b)" --to "$(addr b)" --count 1000 \
      --interval-ms 1 > "$out/probe-$tag.txt"
    common=(--domain 7 --startup-timeout 40 --mode realtime --period "$period" --participant-lease-ms 2000)
    start() {  # host, log name, command...
      local h=$1 name=$2
      shift 2
      ip netns exec "$(ns $h)" env FASTRTPS_DEFAULT_PROFILES_FILE="$out/fastdds-$h.xml" TSMPC_INSECURE_NETWORK=1 \
        "$@" "${common[@]}" > "$out/$tag-$name.log" 2>&1 &
      pids+=($!)
    }
    pids=()
    start c recorder "$bin/tsmpc-recorder" --db "$db"
    recorder=${pids[-1]}
    start a estimator "$bin/tsmpc-estimator" --system "$system"
    for r in 1 2 3 4; do start b "worker-$r" "$bin/tsmpc-mpc-worker" --system "$system" --region "$r"; done
    start c blender "$bin/tsmpc-blender" --system "$system" --deadline "$deadline"
    start a plant "$bin/tsmpc-plant" --system "$system" --run-id "net-$tag" --steps "$steps"
    plant=${pids[-1]}
    wait "$plant" || echo "network: $tag: the plant exited with $?" >&2
    # The recorder ends after the plant's stop event and its drain (5 s at most); one that has
    # not after 30 s is stopped and the run is marked.
    for _ in $(seq 300); do kill -0 "$recorder" 2> /dev/null || break; sleep 0.1; done
    if kill -0 "$recorder" 2> /dev/null; then
      echo "network: $tag: the recorder did not end 30 s after the plant; stopped" >&2
      kill "$recorder"
    fi
    wait "$recorder" || echo "network: $tag: the recorder exited with $?" >&2
    for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
    for p in "${pids[@]}"; do wait "$p" 2> /dev/null || true; done
    pids=()
    if [ $impaired = 1 ]; then
      "$root/scripts/impair.sh" lift --netns "$(ns a)" > "$out/impair-$tag.txt"
    else
      : > "$out/impair-$tag.txt"
    fi
    rm -rf "$out/analysis-$tag"
    "$bin/tsmpc-analyze" report "$db" --out "$out/analysis-$tag" > /dev/null 2>&1 || echo "network: $tag: tsmpc-analyze failed" >&2
    q() { sqlite3 "$db" "$1"; }
    missed=$(q "SELECT count(*) FROM events WHERE kind = 'deadline_miss' AND source = 'plant'")
    late=$(q "SELECT count(*) FROM events WHERE kind = 'late_sample' AND source = 'plant'")
    degraded=$(q "SELECT count(*) FROM command WHERE degraded = 1")
    states=$(q "SELECT count(*) FROM plant_state")
    commands=$(q "SELECT count(*) FROM command")
    verdict=$(q "SELECT replace(kind, 'recording_', '') FROM events WHERE source = 'recorder' AND kind LIKE 'recording_%' LIMIT 1")
    verdict=${verdict:-none}
    tail_err=$(q "SELECT printf('%.4f', max(e)) FROM (SELECT max(abs(xt1 - ydes1), abs(xt3 - ydes2), abs(xt5 - ydes3)) AS e FROM plant_state WHERE step >= $steps - 100)")
    # State-to-command latency, ms, p50 and p99 (nearest rank).
    read -r s2c50 s2c99 < <(q "SELECT (c.src_ns - p.src_ns) / 1e6 FROM command c JOIN plant_state p USING (run_id, step) ORDER BY 1" |
      awk '{ v[NR] = $1 } END { if (NR == 0) { print "nan nan"; exit } i50 = int(0.5 * NR + 0.999); i99 = int(0.99 * NR + 0.999); printf "%.2f %.2f\n", v[i50], v[i99] }')
    idx=$(python3 - "$out/analysis-$tag/report.json" << 'EOF'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
    c = next(c for c in r["channels"] if c["output"] == "theta")
    print("%.3f %s %.1f %.4f %.3g %d" % (c["RT"], ("%.3f" % c["ST"]) if c["settled"] else "nan", c["OV"], c["SE"], c["CEE"],
                                        1 if not r["actuation"]["mismatches"] else 0))
except Exception as e:
    print("nan nan nan nan nan 0")
EOF
)
    read -r rt st ov se cee act <<< "$idx"
    pt="$out/probe-$tag.txt" it="$out/impair-$tag.txt"
    pct() { if [ "$states" = 0 ]; then echo nan; else awk -v m="$1" -v n="$steps" 'BEGIN{printf "%.1f", 100 * m / n}'; fi; }
    echo "$d,$l,$(get delay_ms_p50 "$pt"),$(get delay_ms_p99 "$pt"),$(get loss_pct "$pt"),$(get dropped_pct "$it"),$(get hold_ms_p50 "$it"),$(get hold_ms_p99 "$it"),$missed,$(pct "$missed"),$late,$degraded,$(pct "$degraded"),$rt,$st,$ov,$se,$cee,$tail_err,$s2c50,$s2c99,$states,$commands,$act,$verdict,$load1" >> "$csv"
    tail -n 1 "$csv" >&2
  done
done
trap - EXIT
cleanup
fi
[ -f "$csv" ] || { echo "network: $csv: no such file" >&2; exit 2; }

# The table.
md="$out/network.md"
{
  echo "| delay [ms] | loss [%] | probe p50 / p99 [ms] | probe loss [%] | missed [%] | late | degraded [%] | theta RT / ST [s] | theta OV [%] | tail err [rad] | state-to-command p50 / p99 [ms] | states / commands | actuation | recording | load |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
  tail -n +2 "$csv" | awk -F, '{ printf "| %s | %s | %s / %s | %s | %s | %s | %s | %s / %s | %s | %s | %s / %s | %s / %s | %s | %s | %s |\n", $1, $2, $3, $4, $5, $10, $11, $13, $14, $15, $16, $19, $20, $21, $22, $23, ($24 == 1 ? "ok" : ($22 == 0 ? "no run" : "mismatch")), $25, $26 }'
} > "$md"

# The plots: one line per loss against the delay.
plot() {  # png, column, y label
  local series=""
  for l in $losses; do
    awk -F, -v l="$l" -v c="$2" 'NR > 1 && $2 == l && $c != "nan" { print $1, $c }' "$csv" > "$out/.series-$l"
    series+="${series:+, }'$out/.series-$l' using 1:2 with linespoints title 'loss $l %'"
  done
  gnuplot << EOF
set terminal pngcairo size 800,500
set output '$1'
set xlabel 'one-way delay [ms] (20 % jitter, $direction)'
set ylabel '$3'
set key top left
set grid
plot $series
EOF
  rm -f "$out"/.series-*
}
plot "$out/missed.png" 10 "missed periods [%] (period $period s)"
plot "$out/settling.png" 15 "theta settling time [s] (unsettled runs left out)"
echo "network: wrote $csv, $md, $out/missed.png, $out/settling.png" >&2
