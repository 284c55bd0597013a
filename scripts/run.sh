#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the default scenario.
# Until the distributed system lands this is the in-process closed loop (tsmpc-sim).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$BUILD_DIR" -j "$(nproc)" --target tsmpc-sim
mkdir -p runs
"$BUILD_DIR"/bin/tsmpc-sim --config deploy/config/paper-step.yaml --out runs/paper-step.csv
