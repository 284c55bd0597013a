#!/usr/bin/env bash
# The container tests' fixture (ctest FIXTURES_SETUP / FIXTURES_CLEANUP, label `container`):
#   fixture.sh image BUILD_DIR NAME_FILE   the image of BUILD_DIR's programs (container-image.sh
#                                          --from-build: cached by the hash of its inputs), its
#                                          name written to NAME_FILE for the test
#   fixture.sh cleanup PROJECT...          removes every container of these tsmpc-launch projects
#                                          (a killed test's); the image stays, as the cache
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
export CONTAINERS_CONF="${CONTAINERS_CONF:-$root/deploy/podman/containers.conf}"
case "${1:-}" in
  image)
    [ $# -eq 3 ] || { echo "fixture: usage: fixture.sh image BUILD_DIR NAME_FILE" >&2; exit 2; }
    rm -f "$3"
    start=$(date +%s)
    name="$(bash "$root/scripts/container-image.sh" --from-build "$2")"
    echo "fixture: image $name ready in $(( $(date +%s) - start )) s"
    echo "$name" > "$3"
    ;;
  cleanup)
    shift
    for project in "$@"; do
      ids="$(podman ps -aq --filter "label=io.tsmpc.launch.project=$project")"
      if [ -n "$ids" ]; then
        echo "fixture: removing containers of $project: $ids"
        # shellcheck disable=SC2086 # one id per word
        podman rm -f -t 0 $ids
      fi
    done
    ;;
  *) echo "fixture: unknown command '${1:-}' (image or cleanup)" >&2; exit 2 ;;
esac
