# tsmpc deployment: one service per process of the distributed TSMPC.
#
# Three ways to run it (docs/launch.md), from the repository root:
#   build/bin/tsmpc-launch up [-f deploy/compose.yaml] [--profile standby]      natively (standby: TSMPC_FAILOVER=1)
#   build/bin/tsmpc-launch up --engine podman [--image tsmpc:<hash>] [...]     one podman container per service
#   build/bin/tsmpc-launch up --engine docker [...]                             Docker (plain docker compose refuses
#                                                                              the per-region services: docs/launch.md)
# The image: scripts/container-image.sh [--from-build build] (deploy/Dockerfile).
#
# Environment (interpolated by tsmpc-launch, as docker compose would):
#   TSMPC_DOMAIN   DDS domain id (default 0)           TSMPC_MODE    lockstep | realtime
#   TSMPC_SYSTEM   system configuration (YAML)         TSMPC_PERIOD  realtime period, s (0 = Ts)
#   TSMPC_DB       run database (SQLite)               TSMPC_PROFILES Fast DDS XML (transport; empty = this host only)
#   TSMPC_RUNS     containers: the host directory mounted as runs/ in the recorder's container
#                  (default ../runs, relative to this file); with it, TSMPC_DB=runs/NAME.db
#   TSMPC_TUNING_OA<N>   region N's tuning file, N = 1..V (default: the system file's own tuning)
#   TSMPC_SECURITY_DIR   secure mode: DDS Security material from deploy/security/init.sh DIR
#                        (empty = plain; each service uses the identity of its name; with Docker
#                        mount DIR read-only at the same path). Not with discovery-server.xml.
#
# Every service exits when the plant publishes the end of the run, so `up` returns when the run
# is over; the recorder stops last, after draining what it received.
#
# Controllers (docs/operations.md): each worker has a fixed --controller-id (inside containers
# every process is pid 1, so the default id <method>-r<N>-<pid> would not be unique) and an
# ownership --strength (primary 10). Profile `standby` adds a hot standby per region
# (mpc-oaN-standby, strength 5): it answers every step, the readers use it only when the primary
# is dead or stops answering, which they notice only with failover on:
#   TSMPC_FAILOVER=1 tsmpc-launch up --profile standby
# (--failover on the workers, the blender and the recorder: local-control liveliness and
# deadlines, about half of a step's context switches, so off unless there is a standby).
# `tsmpcctl swap` replaces a controller live (strength + 10), failover or not.
# Profile `view` adds the live view (tsmpc-bridge, docs/view.md): the page at
# http://127.0.0.1:8765/ and Foxglove's ws://127.0.0.1:8765; it only reads, never delays the loop:
#   tsmpc-launch up --profile view        (TSMPC_VIEW_PORT; TSMPC_VIEW_ADDRESS beyond loopback
#                                          needs TSMPC_VIEW_ALLOW_REMOTE=1: anyone reaching it reads the run)
name: tsmpc

# The regions: the vertices of this system file's model (read by tsmpc-launch; the services read
# the same file). The per-region services below have one instance per region.
x-tsmpc-regions:
  system: ${TSMPC_SYSTEM:-deploy/config/paper-step.yaml}

x-tsmpc-service: &tsmpc
  image: tsmpc:latest
  build:
    context: ..
    dockerfile: deploy/Dockerfile
  # Fast DDS uses shared memory between processes on one host: containers must share the host's
  # IPC namespace (/dev/shm segments) and network namespace (so the SHM locators and the UDP
  # discovery addresses they announce are the same host's), hence host mode for both.
  network_mode: host
  ipc: host
  environment:
    # Empty (the default): closed to the network. The services then use shared memory and UDP on
    # 127.0.0.1 only, no multicast (common/dds qos.cpp). udp.xml and discovery-server.xml reach
    # other hosts: the services refuse to start with them unless TSMPC_SECURITY_DIR is set (DDS
    # Security) or TSMPC_INSECURE_NETWORK=1 says so explicitly (a warning in every log and an
    # insecure_network event in the run). docs/operations.md, docs/security.md.
    FASTRTPS_DEFAULT_PROFILES_FILE: ${TSMPC_PROFILES:-}
    TSMPC_SECURITY_DIR: ${TSMPC_SECURITY_DIR:-}
    TSMPC_INSECURE_NETWORK: ${TSMPC_INSECURE_NETWORK:-}
    # The services obey only writers of their own deployment (tsmpc-launch sets a token per
    # `up` when none is given; with Docker Compose set it yourself for a unique one).
    TSMPC_DEPLOYMENT: ${TSMPC_DEPLOYMENT:-}
  stop_signal: SIGTERM
  stop_grace_period: 10s

services:
  bridge:
    <<: *tsmpc
    command: >-
      tsmpc-bridge --domain ${TSMPC_DOMAIN:-0} --mode ${TSMPC_MODE:-lockstep}
      --period ${TSMPC_PERIOD:-0} ${TSMPC_FAILOVER:+--failover}
      --address ${TSMPC_VIEW_ADDRESS:-127.0.0.1} --port ${TSMPC_VIEW_PORT:-8765}
      ${TSMPC_VIEW_ALLOW_REMOTE:+--allow-remote}
    profiles: [view]
    restart: "no"

  recorder:
    <<: *tsmpc
    command: >-
      tsmpc-recorder --domain ${TSMPC_DOMAIN:-0} --mode ${TSMPC_MODE:-lockstep}
      --period ${TSMPC_PERIOD:-0} --system ${TSMPC_SYSTEM:-deploy/config/paper-step.yaml}
      --db ${TSMPC_DB:-runs/tsmpc-runs.db} ${TSMPC_FAILOVER:+--failover}
    # Container: the run database outlives the container (default relative to this file: ../runs).
    volumes: ["${TSMPC_RUNS:-../runs}:/opt/tsmpc/runs"]
    restart: "no"

  estimator:
    <<: *tsmpc
    command: >-
      tsmpc-estimator --domain ${TSMPC_DOMAIN:-0} --mode ${TSMPC_MODE:-lockstep}
      --period ${TSMPC_PERIOD:-0} --system ${TSMPC_SYSTEM:-deploy/config/paper-step.yaml}
    depends_on: [recorder]
    restart: on-failure:3

  # One worker per region, as many regions as the model of TSMPC_SYSTEM has vertices
  # (x-tsmpc-regions above): tsmpc-launch makes instance N of each per-region service with
  # TSMPC_REGION=N and TSMPC_REGION_TUNING=$TSMPC_TUNING_OA<N> (docs/launch.md, "Per-region
  # services"). docker compose has no per-instance index: it refuses this file (TSMPC_REGION).
  mpc-oa:
    <<: *tsmpc
    x-tsmpc-per-region:
      name: mpc-oa${TSMPC_REGION}
      variables: {TSMPC_REGION_TUNING: TSMPC_TUNING_OA}
    command: >-
      tsmpc-mpc-worker --region ${TSMPC_REGION:?set per instance by tsmpc-launch (docs/launch.md)}
      --domain ${TSMPC_DOMAIN:-0} --mode ${TSMPC_MODE:-lockstep}
      --period ${TSMPC_PERIOD:-0} --system ${TSMPC_SYSTEM:-deploy/config/paper-step.yaml}
      ${TSMPC_REGION_TUNING:+--tuning ${TSMPC_REGION_TUNING}}
      --controller-id oa${TSMPC_REGION}-primary --strength 10 ${TSMPC_FAILOVER:+--failover}
    depends_on: [recorder]
    restart: on-failure:3

  mpc-oa-standby:
    <<: *tsmpc
    x-tsmpc-per-region:
      name: mpc-oa${TSMPC_REGION}-standby
      variables: {TSMPC_REGION_TUNING: TSMPC_TUNING_OA}
    command: >-
      tsmpc-mpc-worker --region ${TSMPC_REGION:?set per instance by tsmpc-launch (docs/launch.md)}
      --domain ${TSMPC_DOMAIN:-0} --mode ${TSMPC_MODE:-lockstep}
      --period ${TSMPC_PERIOD:-0} --system ${TSMPC_SYSTEM:-deploy/config/paper-step.yaml}
      ${TSMPC_REGION_TUNING:+--tuning ${TSMPC_REGION_TUNING}}
      --controller-id oa${TSMPC_REGION}-standby --strength 5 ${TSMPC_FAILOVER:+--failover}
    profiles: [standby]
    depends_on: [recorder]
    restart: on-failure:3

  blender:
    <<: *tsmpc
    command: >-
      tsmpc-blender --domain ${TSMPC_DOMAIN:-0} --mode ${TSMPC_MODE:-lockstep}
      --period ${TSMPC_PERIOD:-0} --system ${TSMPC_SYSTEM:-deploy/config/paper-step.yaml}
      ${TSMPC_FAILOVER:+--failover}
    depends_on: [recorder, estimator, mpc-oa]
    restart: on-failure:3

  plant:
    <<: *tsmpc
    command: >-
      tsmpc-plant --domain ${TSMPC_DOMAIN:-0} --mode ${TSMPC_MODE:-lockstep}
      --period ${TSMPC_PERIOD:-0} --system ${TSMPC_SYSTEM:-deploy/config/paper-step.yaml}
    depends_on: [recorder, estimator, blender]
    restart: "no"
