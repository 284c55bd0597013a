# tsmpc image, two stages on Debian 12 (bookworm):
#   build    the project built with the project's own dependency script (compilers, -dev packages)
#   runtime  the programs, their shared libraries (install-deps.sh --runtime) and deploy/ only
#   podman build -f deploy/Dockerfile -t tsmpc:latest .     (or docker build; context: the repository root)
#   docker compose -f deploy/compose.yaml up [--profile standby]
# deploy/compose.yaml runs every service from this image with network_mode: host and ipc: host
# (Fast DDS shared memory between containers, see the comment there). docs/launch.md has the
# three ways to run the compose file (native, podman, docker).
FROM debian:12 AS build

ARG DEBIAN_FRONTEND=noninteractive
# Dependencies first (cached layer): exactly the packages scripts/install-deps.sh lists.
COPY scripts/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh && rm -rf /var/lib/apt/lists/*

# Build (Release, no tests or benchmarks) and stage every program in /out/bin.
COPY . /src
RUN cmake -S /src -B /src/build -G Ninja -DCMAKE_BUILD_TYPE=Release \
          -DTSMPC_BUILD_TESTS=OFF -DTSMPC_BUILD_BENCH=OFF \
 && cmake --build /src/build \
 && mkdir -p /out/bin \
 && install -s -m 0755 /src/build/bin/tsmpc-plant /src/build/bin/tsmpc-estimator \
                       /src/build/bin/tsmpc-mpc-worker /src/build/bin/tsmpc-blender \
                       /src/build/bin/tsmpc-recorder /src/build/bin/tsmpcctl \
                       /src/build/bin/tsmpc-launch /src/build/bin/tsmpc-sim \
                       /src/build/bin/tsmpc-tune /src/build/bin/tsmpc-analyze /out/bin/

FROM debian:12 AS runtime

ARG DEBIAN_FRONTEND=noninteractive
COPY scripts/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh --runtime && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /tmp/install-deps.sh
COPY --from=build /out/bin/ /usr/local/bin/

# Commands in deploy/compose.yaml use paths relative to this directory (deploy/config/...,
# runs/...), as they do natively from the repository root.
WORKDIR /opt/tsmpc
COPY deploy/ /opt/tsmpc/deploy/
RUN mkdir -p /opt/tsmpc/runs
# No transport profile: the closed default (shared memory, UDP on 127.0.0.1; common/dds qos.cpp),
# which with `network_mode: host` and `ipc: host` spans the containers of one host.

# Default: the whole deployment in one container with the native launcher; compose overrides
# the command per service.
CMD ["tsmpc-launch", "up", "-f", "deploy/compose.yaml"]
