#!/usr/bin/env bash
# The test command: installs what is missing, builds everything (Release), runs the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
# podman, runc, debootstrap: the `container` tests build the image and run compose.yaml in it.
bash scripts/install-deps.sh --containers
# Node.js, npm, Chromium and tests/node's pinned peers: independent clients of the bridge and the MCAP export.
bash scripts/install-deps.sh --test-tools
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR" -j "$(nproc)"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc)" --timeout 600
