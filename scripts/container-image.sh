#!/usr/bin/env bash
# Builds deploy/Dockerfile's image once per set of inputs and prints its name, tsmpc:<hash of the
# inputs> (also tagged tsmpc:latest, which deploy/compose.yaml uses). Unchanged inputs reuse the
# image. Engine: podman (default; set up here when missing, docs/launch.md "Containers") or docker.
#   scripts/container-image.sh [--engine podman|docker] [--print-name] [--from-build BUILD_DIR]
# Without --from-build: target `runtime`, the project compiled inside the build stage; the inputs
# are the tracked files and uncommitted changes.
# With --from-build BUILD_DIR: target `runtime-prebuilt`, the programs of BUILD_DIR/bin (built on
# this Debian 12 host) stripped into a context of their own with deploy/ and
# scripts/install-deps.sh; the inputs are exactly that context, so an unchanged build reuses the
# image and no compiler runs.
set -euo pipefail

engine=podman
print_only=0
from_build=
while [ $# -gt 0 ]; do
  case "$1" in
    --engine) engine="${2:?--engine needs podman or docker}"; shift 2 ;;
    --print-name) print_only=1; shift ;;
    --from-build) from_build="${2:?--from-build needs a build directory}"; shift 2 ;;
    *) echo "container-image: unknown option '$1'" >&2; exit 2 ;;
  esac
done
case "$engine" in podman|docker) ;; *) echo "container-image: --engine must be podman or docker, not '$engine'" >&2; exit 2 ;; esac

root="$(cd "$(dirname "$0")/.." && pwd)"
cleanup=()
trap 'rm -rf "${cleanup[@]}"' EXIT

# Files of `dir` (relative names) as a context would carry them: tracked and untracked but not
# ignored (git), else every file but build outputs and run databases.
context_files() {
  local dir="$1"
  if git -C "$root" rev-parse --git-dir > /dev/null 2>&1; then
    git -C "$root" ls-files -co --exclude-standard -z -- "$dir"
  else
    (cd "$root" && find "$dir" -path ./build -prune -o -path ./runs -prune -o -type f -print0)
  fi
}

if [ -n "$from_build" ]; then
  [ -d "$from_build/bin" ] || { echo "container-image: --from-build '$from_build' has no bin/ (not a build directory)" >&2; exit 2; }
  target=runtime-prebuilt
  context="$(mktemp -d /var/tmp/tsmpc-context.XXXXXX)"
  cleanup+=("$context")
  bash "$root/scripts/stage-programs.sh" "$from_build" "$context/bin"
  mkdir -p "$context/scripts"
  cp "$root/scripts/install-deps.sh" "$context/scripts/"
  (cd "$root" && context_files deploy | xargs -0 -r cp --parents -t "$context")
  # Names, modes and contents of exactly what the build sees.
  name="tsmpc:$(cd "$context" && find . -type f -print0 | sort -z |
    while IFS= read -r -d '' f; do printf '%s %s ' "$(stat -c %a "$f")" "$f"; sha256sum < "$f"; done |
    sha256sum | cut -c1-16)"
else
  target=runtime
  context="$root"
  # The image depends on every tracked file (the build context) and on uncommitted changes.
  if git -C "$root" rev-parse --git-dir > /dev/null 2>&1; then
    hash="$({ git -C "$root" ls-files -s; git -C "$root" diff HEAD --binary; git -C "$root" ls-files -o --exclude-standard -z | xargs -0 -r -I{} sha256sum "$root/{}"; } | sha256sum | cut -c1-16)"
  else
    hash="$( (cd "$root" && context_files . | sort -z | xargs -0 sha256sum) | sha256sum | cut -c1-16)"
  fi
  name="tsmpc:$hash"
fi
if [ "$print_only" = 1 ]; then echo "$name"; exit 0; fi

if [ "$engine" = podman ]; then
  bash "$root/scripts/install-deps.sh" --containers >&2
  export CONTAINERS_CONF="${CONTAINERS_CONF:-$root/deploy/podman/containers.conf}"
  # No registry can be reached: debian:12 is made from the mirror apt already uses.
  if ! podman image exists debian:12; then
    mirror="$(awk '/^URIs:/{print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)"
    mirror="${mirror:-http://deb.debian.org/debian}"
    rootfs="$(mktemp -d /var/tmp/tsmpc-rootfs.XXXXXX)"
    cleanup+=("$rootfs")
    echo "container-image: making debian:12 with debootstrap from $mirror" >&2
    debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >&2
    if [ -f /etc/apt/sources.list.d/debian.sources ]; then
      cp /etc/apt/sources.list.d/debian.sources "$rootfs/etc/apt/sources.list.d/"
      rm -f "$rootfs/etc/apt/sources.list"
    fi
    rm -rf "$rootfs"/var/cache/apt/archives/*.deb
    tar -C "$rootfs" -c . | podman import - debian:12 >&2
  fi
  if podman image exists "$name"; then echo "$name"; exit 0; fi
  echo "container-image: building $name (podman, target $target)" >&2
  podman build --network host --target "$target" --ignorefile "$root/deploy/Dockerfile.dockerignore" \
    -f "$root/deploy/Dockerfile" -t "$name" -t tsmpc:latest "$context" >&2
else
  if docker image inspect "$name" > /dev/null 2>&1; then echo "$name"; exit 0; fi
  echo "container-image: building $name (docker, target $target)" >&2
  # docker reads deploy/Dockerfile.dockerignore next to the Dockerfile by itself (BuildKit).
  docker build --target "$target" -f "$root/deploy/Dockerfile" -t "$name" -t tsmpc:latest "$context" >&2
fi
echo "$name"
