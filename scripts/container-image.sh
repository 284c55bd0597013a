#!/usr/bin/env bash
# Builds deploy/Dockerfile's image once per tree and prints its name, tsmpc:<hash of the build
# inputs> (also tagged tsmpc:latest, which deploy/compose.yaml uses). An unchanged tree reuses the
# image. Engine: podman (default; set up here when missing, docs/launch.md "Containers") or docker.
#   scripts/container-image.sh [--engine podman|docker] [--print-name]
set -euo pipefail

engine=podman
print_only=0
while [ $# -gt 0 ]; do
  case "$1" in
    --engine) engine="${2:?--engine needs podman or docker}"; shift 2 ;;
    --print-name) print_only=1; shift ;;
    *) echo "container-image: unknown option '$1'" >&2; exit 2 ;;
  esac
done
case "$engine" in podman|docker) ;; *) echo "container-image: --engine must be podman or docker, not '$engine'" >&2; exit 2 ;; esac

root="$(cd "$(dirname "$0")/.." && pwd)"
# The image depends on every tracked file (the build context) and on uncommitted changes.
inputs_hash() {
  if git -C "$root" rev-parse --git-dir > /dev/null 2>&1; then
    { git -C "$root" ls-files -s; git -C "$root" diff HEAD --binary; git -C "$root" ls-files -o --exclude-standard -z | xargs -0 -r -I{} sha256sum "$root/{}"; } | sha256sum | cut -c1-16
  else
    (cd "$root" && find . -path ./build -prune -o -path ./runs -prune -o -type f -print0 | sort -z | xargs -0 sha256sum) | sha256sum | cut -c1-16
  fi
}
name="tsmpc:$(inputs_hash)"
if [ "$print_only" = 1 ]; then echo "$name"; exit 0; fi

if [ "$engine" = podman ]; then
  need=()
  for p in podman runc debootstrap; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
  done
  if [ ${#need[@]} -gt 0 ]; then
    [ "$(id -u)" -eq 0 ] || { echo "container-image: needs ${need[*]} (run as root to install them)" >&2; exit 1; }
    echo "container-image: installing ${need[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q >&2
    apt-get install -y -q --no-install-recommends "${need[@]}" >&2
  fi
  export CONTAINERS_CONF="${CONTAINERS_CONF:-$root/deploy/podman/containers.conf}"
  # No registry can be reached: debian:12 is made from the mirror apt already uses.
  if ! podman image exists debian:12; then
    mirror="$(awk '/^URIs:/{print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)"
    mirror="${mirror:-http://deb.debian.org/debian}"
    rootfs="$(mktemp -d /var/tmp/tsmpc-rootfs.XXXXXX)"
    trap 'rm -rf "$rootfs"' EXIT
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
  echo "container-image: building $name (podman)" >&2
  podman build --network host --ignorefile "$root/deploy/Dockerfile.dockerignore" -f "$root/deploy/Dockerfile" \
    -t "$name" -t tsmpc:latest "$root" >&2
else
  if docker image inspect "$name" > /dev/null 2>&1; then echo "$name"; exit 0; fi
  echo "container-image: building $name (docker)" >&2
  docker build -f "$root/deploy/Dockerfile" -t "$name" -t tsmpc:latest "$root" >&2
fi
echo "$name"
