#!/usr/bin/env bash
# Realtime capacity of the distributed system on this machine: for each rate, the eight services
# of deploy/compose.yaml (tsmpc-launch, realtime, recorder on) run the 4 ms scenario re-sampled at
# that rate for --seconds of real time. Per rate: missed periods (plant), degraded commands
# (blender), CPU per step of all eight processes, and whether the recording is complete. CPU per
# step is the difference of two runs (user + sys of the launcher and every service it reaped):
# the long one less a 10-step one, over the steps between them, so start-up, discovery and the
# recorder's drain are not counted as loop cost. Also the machine's steal time over the long run
# (/proc/stat, % of the CPUs): on a VM the misses follow it (docs/performance.md). Writes capacity.md (a table),
# capacity.csv and capacity.png (missed % against the rate) into --out.
#   bench/capacity.sh [--rates "250 500 1000"] [--seconds 10] [--out DIR] [--bin DIR] [--domain N]
# A benchmark, never a test: the machine is shared, so read the numbers next to the load shown.
set -euo pipefail

rates="250 500 1000"
seconds=10
root="$(cd "$(dirname "$0")/.." && pwd)"
out="$root/runs/capacity"
bin="$root/build/bin"
domain=71
while [ $# -gt 0 ]; do
  case "$1" in
    --rates) rates="${2:?}"; shift 2 ;;
    --seconds) seconds="${2:?}"; shift 2 ;;
    --out) out="${2:?}"; shift 2 ;;
    --bin) bin="${2:?}"; shift 2 ;;
    --domain) domain="${2:?}"; shift 2 ;;
    *) echo "capacity: unknown option '$1'" >&2; exit 2 ;;
  esac
done
for r in $rates; do
  [[ "$r" =~ ^[0-9]+$ ]] && [ "$r" -ge 1 ] && [ "$r" -le 5000 ] || { echo "capacity: rate '$r' is not an integer in 1..5000 Hz" >&2; exit 2; }
done
[[ "$seconds" =~ ^[0-9]+$ ]] && [ "$seconds" -ge 1 ] || { echo "capacity: --seconds '$seconds' is not a positive integer" >&2; exit 2; }
[ -x "$bin/tsmpc-launch" ] || { echo "capacity: $bin/tsmpc-launch not built" >&2; exit 2; }
command -v sqlite3 > /dev/null || { echo "capacity: sqlite3 missing (scripts/install-deps.sh)" >&2; exit 2; }
mkdir -p "$out"
cd "$root"  # compose.yaml's relative paths (deploy/config, runs) resolve from the repository root
base="$root/deploy/config/paper-step-4ms.yaml"

csv="$out/capacity.csv"
echo "rate_hz,ts_s,steps,missed,missed_pct,degraded,degraded_pct,cpu_us_per_step,complete,load1,steal_pct" > "$csv"
steal_ticks() { awk '$1 == "cpu" { print $9 }' /proc/stat; }
for r in $rates; do
  ts=$(awk -v r="$r" 'BEGIN{printf "%.9g", 1.0 / r}')
  steps=$((r * seconds))
  # Prediction horizon kept at 0.3 s (Np = 0.3 / Ts), as the 1 ms and 4 ms files explain.
  np=$(awk -v r="$r" 'BEGIN{n = int(0.3 * r + 0.5); print (n < 5 ? 5 : n)}')
  cfg="$out/scenario-${r}hz.yaml"
  sed -e "s/^  Ts: .*/  Ts: $ts/" -e "s/^  steps: .*/  steps: $steps/" -e "s/name: paper-step-4ms/name: paper-step-${r}hz/" \
      -e "s/np: 75/np: $np/g" "$base" > "$cfg"
  db="$out/runs-${r}hz.db"
  rm -f "$db" "$db-wal" "$db-shm"
  load1=$(cut -d' ' -f1 /proc/loadavg)
  echo "capacity: ${r} Hz (Ts $ts s, Np $np), $steps steps, load $load1 ..." >&2
  # user + sys of tsmpc-launch and every service it reaped (getrusage(RUSAGE_CHILDREN) of time).
  launch() {  # config, database, time file, log
    TSMPC_DOMAIN="$domain" TSMPC_MODE=realtime TSMPC_PERIOD="$ts" TSMPC_SYSTEM="$1" TSMPC_DB="$2" \
      /usr/bin/time -o "$3" -f "%U %S %e" "$bin/tsmpc-launch" up -f "$root/deploy/compose.yaml" --bin-dir "$bin" > "$4" 2>&1
  }
  short_cfg="$out/scenario-${r}hz-10.yaml"
  sed -e "s/^  steps: .*/  steps: 10/" "$cfg" > "$short_cfg"
  rm -f "$out/fixed.db"*
  launch "$short_cfg" "$out/fixed.db" "$out/time-${r}hz-10.txt" "$out/launch-${r}hz-10.log" ||
    echo "capacity: ${r} Hz: the 10-step run failed; see $out/launch-${r}hz-10.log" >&2
  times_file="$out/time-${r}hz.txt"
  st0=$(steal_ticks)
  launch "$cfg" "$db" "$times_file" "$out/launch-${r}hz.log" ||
    echo "capacity: ${r} Hz: the run failed; see $out/launch-${r}hz.log" >&2
  st1=$(steal_ticks)
  run=$(sqlite3 "$db" "SELECT run_id FROM runs ORDER BY started_at DESC LIMIT 1" 2>/dev/null || true)
  if [ -z "$run" ]; then
    echo "$r,$ts,$steps,,,,,,no,$load1," >> "$csv"
    continue
  fi
  stop=$(sqlite3 "$db" "SELECT text FROM events WHERE run_id='$run' AND kind='stop' AND source='plant' LIMIT 1")
  done_steps=$(sed -n 's/.*"steps":\([0-9]*\).*/\1/p' <<< "$stop")
  missed=$(sed -n 's/.*"missed_commands":\([0-9]*\).*/\1/p' <<< "$stop")
  degraded=$(sed -n 's/.*"degraded_commands":\([0-9]*\).*/\1/p' <<< "$stop")
  complete=$(sqlite3 "$db" "SELECT count(*) FROM events WHERE run_id='$run' AND kind='recording_complete'")
  read -r u s e < "$times_file"
  read -r u0 s0 e0 < "$out/time-${r}hz-10.txt"
  awk -v r="$r" -v ts="$ts" -v n="${done_steps:-0}" -v m="${missed:-0}" -v d="${degraded:-0}" -v u="$u" -v s="$s" \
      -v u0="$u0" -v s0="$s0" -v c="$complete" -v l="$load1" -v st="$((st1 - st0))" -v e="$e" -v hz="$(getconf CLK_TCK)" \
      -v cpus="$(nproc)" 'BEGIN{
        mp = n ? 100.0 * m / n : 0; dp = n ? 100.0 * d / n : 0; cpu = n > 10 ? 1e6 * (u + s - u0 - s0) / (n - 10) : 0
        sp = e > 0 ? 100.0 * st / hz / (e * cpus) : 0
        printf "%d,%s,%d,%d,%.4f,%d,%.4f,%.0f,%s,%s,%.2f\n", r, ts, n, m, mp, d, dp, cpu, (c > 0 ? "yes" : "no"), l, sp }' >> "$csv"
done

{
  echo "| rate | Ts | steps | missed periods | degraded commands | CPU per step (8 processes) | recording complete | load before | steal (% of CPUs) |"
  echo "|---:|---:|---:|---:|---:|---:|---|---:|---:|"
  tail -n +2 "$csv" | awk -F, '{printf "| %s Hz | %s s | %s | %s (%s %%) | %s (%s %%) | %s us | %s | %s | %s |\n", $1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11}'
} > "$out/capacity.md"
cat "$out/capacity.md"

if command -v gnuplot > /dev/null; then
  gnuplot <<EOF
set terminal pngcairo size 800,500
set output "$out/capacity.png"
set datafile separator ","
set title "Realtime capacity: missed periods against the rate (8 processes, 2 cores)"
set xlabel "rate (Hz)"
set ylabel "missed periods (%)"
set logscale x
set grid
plot "$csv" every ::1 using 1:5 with linespoints lw 2 pt 7 title "missed %", \
     "$csv" every ::1 using 1:7 with linespoints lw 2 pt 5 title "degraded %"
EOF
  echo "capacity: plot $out/capacity.png" >&2
fi
