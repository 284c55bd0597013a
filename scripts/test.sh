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
# ccache (installed with the build tools): a machine that ran the suite before rebuilds only what
# changed, whatever directory the clone is in; a fresh one pays a few percent for it.
[ "$(id -u)" -eq 0 ] && default_cache=/var/cache/tsmpc/ccache || default_cache="$HOME/.cache/tsmpc-ccache"
export CCACHE_DIR=${CCACHE_DIR:-$default_cache} CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
mkdir -p "$CCACHE_DIR"
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER_LAUNCHER=ccache
cmake --build "$BUILD_DIR" -j "$(nproc)"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc)" --timeout 600
