#!/usr/bin/env bash
# The main job: installs what is missing, builds, launches the full distributed system
# (deploy/compose.yaml: plant, estimator, 4 MPC workers, blender, recorder; lockstep) on the
# default scenario with tsmpc-launch, waits for the run to end, and prints the analysis report.
#
# Environment: TSMPC_DOMAIN (default 0), TSMPC_MODE, TSMPC_SYSTEM, TSMPC_DB (default runs/tsmpc-runs.db),
# BUILD_DIR (default build).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$BUILD_DIR" -j "$(nproc)" --target \
  tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder tsmpc-launch tsmpc-analyze

mkdir -p runs
export TSMPC_DB=${TSMPC_DB:-runs/tsmpc-runs.db}
log=$(mktemp /tmp/tsmpc-main.XXXXXX.log)
echo "== launching deploy/compose.yaml (domain ${TSMPC_DOMAIN:-0}, ${TSMPC_MODE:-lockstep}); log: $log"
rc=0
"$BUILD_DIR"/bin/tsmpc-launch up -f deploy/compose.yaml > "$log" 2>&1 || rc=$?
if [ "$rc" -ne 0 ]; then
  echo "run failed (tsmpc-launch exit $rc); last lines of the log:" >&2
  tail -n 30 "$log" >&2
  exit "$rc"
fi
grep -E "plant +\| .*ended after" "$log" | sed 's/^.*\] info /plant: /' || true
grep -E "recorder +\| .*recorded run" "$log" | sed 's/^.*\] info /recorder: /' || true
run_id=$(grep -oE "run-[0-9TZ]+-[0-9]+-[0-9]+" "$log" | head -1)
out="runs/analysis-$run_id"
echo "== recording: $TSMPC_DB (run $run_id); report, CSV, JSON and plots in $out/"
"$BUILD_DIR"/bin/tsmpc-analyze report "$TSMPC_DB" --run "$run_id" --out "$out"
