#!/usr/bin/env bash
# Runs the distributed TSMPC: its processes (plant, estimator, one mpc-worker per vertex of the
# system file's model, blender, recorder) on one DDS domain, lockstep by default, on the default scenario. Waits for the run to
# end, prints where the recording is and a summary.
#
#   scripts/run-system.sh [--domain N] [--system FILE] [--db FILE] [--bin DIR] [--mode lockstep|realtime]
#                         [--period S] [--steps N] [--logs DIR]
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
domain=42
system="$here/deploy/config/paper-step.yaml"
bin=""
mode=lockstep
period=0
steps=""
db=""
logs=""
while [ $# -gt 0 ]; do
  case "$1" in
    --domain) domain="$2"; shift 2 ;;
    --system) system="$2"; shift 2 ;;
    --db) db="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    --mode) mode="$2"; shift 2 ;;
    --period) period="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --logs) logs="$2"; shift 2 ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "run-system: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ -z "$bin" ]; then
  for d in "$here/build/bin" "$here/build-dds/bin"; do [ -x "$d/tsmpc-plant" ] && { bin="$d"; break; }; done
fi
[ -n "$bin" ] && [ -x "$bin/tsmpc-plant" ] || { echo "run-system: no tsmpc binaries (build first, or --bin DIR)" >&2; exit 2; }
[ -f "$system" ] || { echo "run-system: system configuration '$system' not found" >&2; exit 2; }
[[ "$domain" =~ ^[0-9]+$ ]] && [ "$domain" -le 232 ] || { echo "run-system: --domain must be 0..232" >&2; exit 2; }
[ -n "$db" ] || db="$PWD/tsmpc-runs.db"
# The regions: the model's vertices, as tsmpc-launch expands deploy/compose.yaml's per-region worker.
regions=$(cd "$here" && TSMPC_SYSTEM="$(realpath "$system")" "$bin/tsmpc-launch" config --services | grep -c '^mpc-oa[0-9]*$') ||
  { echo "run-system: cannot read the model of '$system' (tsmpc-launch config above)" >&2; exit 2; }
[ -n "$logs" ] || logs="$(mktemp -d /tmp/tsmpc-run.XXXXXX)"
mkdir -p "$logs"

common=(--domain "$domain" --mode "$mode" --period "$period" --system "$system")
# One deployment token for the eight processes (they obey only writers that announce it; docs/topics.md).
export TSMPC_DEPLOYMENT="${TSMPC_DEPLOYMENT:-run-system-$$-$(date +%s%N)}"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT INT TERM

start() {  # name, binary, args...
  local name="$1"; shift
  "$@" >"$logs/$name.log" 2>&1 &
  pids+=("$!")
}
start recorder "$bin/tsmpc-recorder" "${common[@]}" --db "$db"
rec_pid=${pids[-1]}
start estimator "$bin/tsmpc-estimator" "${common[@]}"
for ((r = 1; r <= regions; r++)); do start "mpc-worker-$r" "$bin/tsmpc-mpc-worker" "${common[@]}" --region "$r"; done
start blender "$bin/tsmpc-blender" "${common[@]}"
plant_args=("${common[@]}")
[ -n "$steps" ] && plant_args+=(--steps "$steps")
"$bin/tsmpc-plant" "${plant_args[@]}" >"$logs/plant.log" 2>&1 &
plant_pid=$!
pids+=("$plant_pid")

plant_rc=0; wait "$plant_pid" || plant_rc=$?
rec_rc=0; wait "$rec_pid" || rec_rc=$?
cleanup
trap - EXIT INT TERM

if [ "$plant_rc" -ne 0 ] || [ "$rec_rc" -ne 0 ]; then
  echo "run-system: plant exited $plant_rc, recorder exited $rec_rc; logs in $logs" >&2
  tail -n 5 "$logs"/*.log >&2
  exit 1
fi
run_id=$(grep -o 'run run-[^:]*' "$logs/plant.log" | head -1 | cut -d' ' -f2)
echo "run $run_id finished ($mode, domain $domain)"
echo "recording: $db (logs: $logs)"
if command -v sqlite3 >/dev/null; then
  sqlite3 -batch "$db" <<SQL
.mode list
.separator " "
SELECT 'steps recorded: ' || (SELECT COUNT(*) FROM plant_state WHERE run_id='$run_id') ||
       ', local controls: ' || (SELECT COUNT(*) FROM local_control WHERE run_id='$run_id') ||
       ', commands: ' || (SELECT COUNT(*) FROM command WHERE run_id='$run_id') ||
       ' (degraded ' || (SELECT COUNT(*) FROM command WHERE run_id='$run_id' AND degraded) || ')' ||
       ', events: ' || (SELECT COUNT(*) FROM events WHERE run_id='$run_id');
SELECT printf('final tracking error (last recorded step): phi %.3e  theta %.3e  psi %.3e rad',
              ydes1 - x1, ydes2 - x3, ydes3 - x5)
  FROM plant_state WHERE run_id='$run_id' ORDER BY step DESC LIMIT 1;
WITH s AS (SELECT solve_us, ROW_NUMBER() OVER (ORDER BY solve_us) AS i, COUNT(*) OVER () AS n
           FROM local_control WHERE run_id='$run_id')
SELECT printf('QP solve time: median %.1f us, p99 %.1f us',
              (SELECT solve_us FROM s WHERE i = (n + 1) / 2),
              (SELECT solve_us FROM s WHERE i = MAX(1, CAST(0.99 * n + 0.999999 AS INT))))
  FROM s LIMIT 1;
SELECT 'plant: ' || text FROM events WHERE run_id='$run_id' AND kind='stop' AND source='plant';
SQL
fi
