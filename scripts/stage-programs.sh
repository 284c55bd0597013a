#!/usr/bin/env bash
# Installs the programs of the tsmpc image, stripped, from BUILD_DIR/bin into OUT_DIR: the one
# list of what the image carries (deploy/Dockerfile's build stage, container-image.sh --from-build).
#   scripts/stage-programs.sh BUILD_DIR OUT_DIR
set -euo pipefail
[ $# -eq 2 ] || { echo "stage-programs: usage: stage-programs.sh BUILD_DIR OUT_DIR" >&2; exit 2; }
build="$1" out="$2"
programs=(tsmpc-plant tsmpc-estimator tsmpc-mpc-worker tsmpc-blender tsmpc-recorder tsmpc-bridge tsmpcctl
          tsmpc-launch tsmpc-sim tsmpc-tune tsmpc-analyze)
missing=()
for p in "${programs[@]}"; do [ -x "$build/bin/$p" ] || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  echo "stage-programs: $build/bin lacks ${missing[*]} (build the project first)" >&2
  exit 1
fi
mkdir -p "$out"
for p in "${programs[@]}"; do install -s -m 0755 "$build/bin/$p" "$out/"; done
