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
# (against delay, one line per loss and variant) into --out.
# Variants (--variants, space-separated RELIABILITY:DEPTH[:LATE]): the services' common options
# --loop-reliability RELIABILITY (reliable | best-effort) and --loop-depth DEPTH, and the plant's
# --late-commands LATE (never-applied | held-if-newer; default never-applied); each point of the
# grid runs every variant in turn, --repeat times (repeat r impairs with seed --seed + r), so the
# variants are compared in the same sitting, interleaved.
#   bench/network.sh [--delays "0 1 2 5"] [--losses "0 1 5 20"] [--period 0.01] [--steps 500]
#                    [--direction egress|both] [--deadline 0.6] [--seed 24] [--out DIR] [--bin DIR]
#                    [--system FILE (deploy/config/paper-step.yaml; its Ts is set to --period)]
#                    [--variants "best-effort:32"] [--repeat 1]
#   bench/network.sh --tables-only --out DIR [--losses ...] [--period ...] [--direction ...]
#     rewrites network.md and the PNGs from DIR/network.csv (e.g. after replacing the row of a run
#     that failed to start by the row of its rerun).
# Root needed (network namespaces, NFQUEUE). A benchmark, never a test: the machine is shared,
# so read the numbers next to the load shown.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
tables_only=0 delays="0 1 2 5" losses="0 1 5 20" period=0.01 steps=500 direction=egress deadline=0.6 seed=24
variants="best-effort:32" repeat=1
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
    --variants) variants="${2:?}"; shift 2 ;;
    --repeat) repeat="${2:?}"; shift 2 ;;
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
[[ "$repeat" =~ ^[1-9][0-9]*$ ]] || { echo "network: --repeat '$repeat' is not a positive integer" >&2; exit 2; }
for v in $variants; do
  [[ "$v" =~ ^(reliable|best-effort):[1-9][0-9]*(:(never-applied|held-if-newer))?$ ]] ||
    { echo "network: --variants: '$v' is not RELIABILITY:DEPTH[:LATE] (reliable|best-effort, a depth >= 1, never-applied|held-if-newer)" >&2; exit 2; }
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

echo "delay_ms,loss_pct,probe_p50_ms,probe_p99_ms,probe_loss_pct,impair_dropped_pct,impair_hold_p50_ms,impair_hold_p99_ms,missed,missed_pct,late,degraded,degraded_pct,rt_s,st_s,ov_pct,se_rad,cee,tail_err_rad,s2c_p50_ms,s2c_p99_ms,states,commands,actuation_ok,recording,load1,variant,rep,tail_phi_rad,tail_theta_rad,tail_psi_rad,applied_unrecorded" > "$csv"
get() { awk -v k="$1" '$1 == k { print $2 }' "$2"; }
run=0
nruns=$(( $(wc -w <<< "$delays") * $(wc -w <<< "$losses") * $(wc -w <<< "$variants") * repeat ))
for d in $delays; do
  for l in $losses; do
   for rp in $(seq "$repeat"); do
    for variant in $variants; do
    IFS=: read -r reliability depth late <<< "$variant"
    late=${late:-never-applied}
    variant="$reliability:$depth:$late"
    run=$((run + 1))
    tag="d${d}-l${l}-${reliability}-${depth}-${late}-r${rp}"
    db="$out/runs-$tag.db"
    rm -f "$db" "$db-wal" "$db-shm"
    load1=$(cut -d' ' -f1 /proc/loadavg)
    echo "network: run $run/$nruns: delay $d ms +- 20 %, loss $l % ($direction), $variant, repeat $rp, period $period s, $steps steps, load $load1 ..." >&2
    impaired=0
    if [ "$d" != 0 ] || [ "$l" != 0 ]; then
      "$root/scripts/impair.sh" apply --netns "$(ns a)" --direction "$direction" --delay-ms "$d" --jitter 0.2 \
        --loss "$l" --seed "$((seed + rp - 1))" --rt-priority 10 > /dev/null
      impaired=1
    fi
    "$bin/tsmpc-impair" probe --from-netns "$(ns a)" --to-netns "$(ns b)" --to "$(addr b)" --count 1000 \
      --interval-ms 1 > "$out/probe-$tag.txt"
    common=(--domain 7 --startup-timeout 40 --mode realtime --period "$period" --participant-lease-ms 2000
            --loop-reliability "$reliability" --loop-depth "$depth")
    start() {  # host, log name, command...
      local h=$1 name=$2
      shift 2
      ip netns exec "$(ns $h)" env FASTRTPS_DEFAULT_PROFILES_FILE="$out/fastdds-$h.xml" TSMPC_INSECURE_NETWORK=1 \
        "$@" "${common[@]}" > "$out/$tag-$name.log" 2>&1 &
      pids+=($!)
    }
    pids=()
    start c recorder "$bin/tsmpc-recorder" --system "$system" --db "$db"
    recorder=${pids[-1]}
    start a estimator "$bin/tsmpc-estimator" --system "$system"
    for r in 1 2 3 4; do start b "worker-$r" "$bin/tsmpc-mpc-worker" --system "$system" --region "$r"; done
    start c blender "$bin/tsmpc-blender" --system "$system" --deadline "$deadline"
    start a plant "$bin/tsmpc-plant" --system "$system" --run-id "net-$tag" --steps "$steps" --late-commands "$late"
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
    tails=$(q "SELECT printf('%.4f,%.4f,%.4f', max(abs(xt1 - ydes1)), max(abs(xt3 - ydes2)), max(abs(xt5 - ydes3))) FROM plant_state WHERE step >= $steps - 100")
    # Commands the plant applied at their own step (the steps without a deadline_miss of the
    # plant) that the recording lacks.
    unrec=$(q "SELECT ($steps - (SELECT count(DISTINCT step) FROM events WHERE kind = 'deadline_miss' AND source = 'plant'))
               - (SELECT count(DISTINCT c.step) FROM command c WHERE c.step < $steps AND NOT EXISTS
                  (SELECT 1 FROM events e WHERE e.kind = 'deadline_miss' AND e.source = 'plant' AND e.step = c.step))")
    # State-to-command latency, ms, p50 and p99 (nearest rank).
    read -r s2c50 s2c99 < <(q "SELECT (c.src_ns - p.src_ns) / 1e6 FROM command c JOIN plant_state p USING (run_id, step) ORDER BY 1" |
      awk '{ v[NR] = $1 } END { if (NR == 0) { print "nan nan"; exit } i50 = int(0.5 * NR + 0.999); i99 = int(0.99 * NR + 0.999); printf "%.2f %.2f\n", v[i50], v[i99] }')
    idx=$(python3 - "$out/analysis-$tag/report.json" << 'EOF'
import json, sys
def num(v, fmt):  # an index that does not exist (never rose, never settled) is null in the JSON
    return fmt % v if isinstance(v, (int, float)) else "nan"
try:
    r = json.load(open(sys.argv[1]))
except Exception:
    print("nan nan nan nan nan 0")
    sys.exit(0)
c = next((c for c in r.get("channels", []) if c.get("output") == "theta"), {})
act = 1 if "actuation" in r and not r["actuation"]["mismatches"] else 0
print(num(c.get("RT"), "%.3f"), num(c.get("ST"), "%.3f") if c.get("settled") else "nan", num(c.get("OV"), "%.1f"),
      num(c.get("SE"), "%.4f"), num(c.get("CEE"), "%.3g"), act)
EOF
)
    read -r rt st ov se cee act <<< "$idx"
    pt="$out/probe-$tag.txt" it="$out/impair-$tag.txt"
    pct() { if [ "$states" = 0 ]; then echo nan; else awk -v m="$1" -v n="$steps" 'BEGIN{printf "%.1f", 100 * m / n}'; fi; }
    echo "$d,$l,$(get delay_ms_p50 "$pt"),$(get delay_ms_p99 "$pt"),$(get loss_pct "$pt"),$(get dropped_pct "$it"),$(get hold_ms_p50 "$it"),$(get hold_ms_p99 "$it"),$missed,$(pct "$missed"),$late,$degraded,$(pct "$degraded"),$rt,$st,$ov,$se,$cee,$tail_err,$s2c50,$s2c99,$states,$commands,$act,$verdict,$load1,$variant,$rp,${tails:-nan,nan,nan},$unrec" >> "$csv"
    tail -n 1 "$csv" >&2
    done
   done
  done
done
trap - EXIT
cleanup
fi
[ -f "$csv" ] || { echo "network: $csv: no such file" >&2; exit 2; }

# The table.
md="$out/network.md"
{
  echo "| delay [ms] | loss [%] | variant | repeat | probe p50 / p99 [ms] | probe loss [%] | missed [%] | late | degraded [%] | theta RT / ST [s] | theta OV [%] | tail err [rad] | state-to-command p50 / p99 [ms] | states / commands | applied, unrecorded | actuation | recording | load |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
  tail -n +2 "$csv" | awk -F, '{ printf "| %s | %s | %s | %s | %s / %s | %s | %s | %s | %s | %s / %s | %s | %s | %s / %s | %s / %s | %s | %s | %s | %s |\n", $1, $2, $27, $28, $3, $4, $5, $10, $11, $13, $14, $15, $16, $19, $20, $21, $22, $23, $32, ($24 == 1 ? "ok" : ($22 == 0 ? "no run" : "mismatch")), $25, $26 }'
} > "$md"

# Per grid point and variant over the repeats: medians and extremes (the A/B comparison).
python3 - "$csv" > "$out/network-summary.md" << 'EOF'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
groups = {}
for r in rows:
    groups.setdefault((float(r["delay_ms"]), float(r["loss_pct"]), r.get("variant") or "-"), []).append(r)
def num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")
def vals(rs, k):
    return sorted(x for x in (num(r.get(k)) for r in rs) if x == x)
def med(rs, k):
    v = vals(rs, k)
    return "%.1f" % statistics.median(v) if v else "nan"
def spread(rs, k):
    v = vals(rs, k)
    return "%.4f [%.4f, %.4f]" % (statistics.median(v), v[0], v[-1]) if v else "nan"
print("| delay [ms] | loss [%] | variant | runs | missed [%] median | degraded [%] median | tail phi [rad] median [min, max] | tail theta [rad] median [min, max] | tail psi [rad] median [min, max] | theta tail > 0.05 rad | applied, unrecorded (sum) | states recorded (min) | actuation ok |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for (d, l, v), rs in groups.items():
    over = sum(1 for r in rs if num(r.get("tail_theta_rad")) > 0.05)
    unrec = int(sum(vals(rs, "applied_unrecorded")))
    states = vals(rs, "states")
    print("| %g | %g | %s | %d | %s | %s | %s | %s | %s | %d of %d | %d | %s | %d of %d |" % (
        d, l, v, len(rs), med(rs, "missed_pct"), med(rs, "degraded_pct"), spread(rs, "tail_phi_rad"),
        spread(rs, "tail_theta_rad"), spread(rs, "tail_psi_rad"), over, len(rs), unrec,
        "%d" % states[0] if states else "nan", sum(1 for r in rs if r["actuation_ok"] == "1"), len(rs)))
EOF

# The plots: one line per loss and variant against the delay (the first repeat).
plot() {  # png, column, y label
  local series="" i=0
  for l in $losses; do
    while IFS= read -r v; do
      i=$((i + 1))
      awk -F, -v l="$l" -v v="$v" -v c="$2" 'NR > 1 && $2 == l && $27 == v && ($28 == 1 || $28 == "") && $c != "nan" { print $1, $c }' "$csv" > "$out/.series-$i"
      if [ -s "$out/.series-$i" ]; then series+="${series:+, }'$out/.series-$i' using 1:2 with linespoints title 'loss $l %${v:+, $v}'"; fi
    done < <(tail -n +2 "$csv" | awk -F, '!seen[$27]++ { print $27 }')
  done
  gnuplot << EOF
set terminal pngcairo size 900,600
set output '$1'
set xlabel 'one-way delay [ms] (20 % jitter, $direction)'
set ylabel '$3'
set key top left font ',9'
set grid
plot $series
EOF
  rm -f "$out"/.series-*
}
plot "$out/missed.png" 10 "missed periods [%] (period $period s)"
plot "$out/settling.png" 15 "theta settling time [s] (unsettled runs left out)"
echo "network: wrote $csv, $md, $out/network-summary.md, $out/missed.png, $out/settling.png" >&2
