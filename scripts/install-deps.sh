#!/usr/bin/env bash
# Installs the Debian 12 packages tsmpc needs, only when some are missing.
# Idempotent: a second run with everything present does nothing but check.
#   install-deps.sh            what building, testing and running need
#   install-deps.sh --runtime  only the shared libraries the installed programs load (the
#                              runtime stage of deploy/Dockerfile)
#   install-deps.sh --containers  what building and running the image with podman needs here
#                              (scripts/container-image.sh, the `container` tests; docs/launch.md)
#   install-deps.sh --test-tools  Node.js, npm and Chromium, and the tests' independent Node.js peers
#                              (tests/node, pinned by its package-lock.json; npm ci when they are
#                              missing or older than the lock file)
set -euo pipefail

RUNTIME_PACKAGES=(
  libfastrtps2.9 libfastcdr1 libfoonathan-memory0.7.2 libtinyxml2-9 libssl3
  libsundials-cvode6
  libyaml-cpp0.7
  libsqlite3-0
  libspdlog1.10 libfmt9
  libdsdp-5.8gf liblapack3 libblas3 libgfortran5
  libzstd1
  libnetfilter-queue1 libnfnetlink0
  libmuparser2v5
)

TEST_TOOL_PACKAGES=(nodejs chromium)

# crun refuses this machine's cgroup v1, hence runc; no registry, hence debootstrap for debian:12.
CONTAINER_PACKAGES=(podman runc debootstrap)

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools
  libeigen3-dev
  libsundials-dev
  libyaml-cpp-dev
  libsqlite3-dev sqlite3
  libcli11-dev
  libspdlog-dev libfmt-dev
  nlohmann-json3-dev
  libgtest-dev libgmock-dev googletest
  libbenchmark-dev
  libdsdp-dev
  gnuplot-nox
  openssl iproute2 procps
  libwebsocketpp-dev libasio-dev libzstd-dev
  libnetfilter-queue-dev iptables nftables
  libmuparser-dev
)

if [ "${1:-}" = "--runtime" ]; then
  PACKAGES=("${RUNTIME_PACKAGES[@]}")
elif [ "${1:-}" = "--containers" ]; then
  PACKAGES=("${CONTAINER_PACKAGES[@]}")
elif [ "${1:-}" = "--test-tools" ]; then
  PACKAGES=("${TEST_TOOL_PACKAGES[@]}")
elif [ $# -gt 0 ]; then
  echo "install-deps: unknown option '$1' (--runtime, --containers or --test-tools)" >&2
  exit 2
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

node_peers() {
  [ "${1:-}" = "--test-tools" ] || return 0
  local dir
  dir="$(cd "$(dirname "$0")/.." && pwd)/tests/node"
  if [ ! -f "$dir/node_modules/.package-lock.json" ] || [ "$dir/package-lock.json" -nt "$dir/node_modules/.package-lock.json" ]; then
    echo "install-deps: npm ci in tests/node"
    (cd "$dir" && npm ci --no-audit --no-fund)
  fi
}

# npm: Debian's package, unless the installed nodejs brings its own (NodeSource's conflicts with it).
if [ "${1:-}" = "--test-tools" ] && ! command -v npm >/dev/null 2>&1; then
  missing+=(npm)
fi

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  node_peers "$@"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing packages (${missing[*]}) and not root; install them or rerun as root" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
node_peers "$@"
