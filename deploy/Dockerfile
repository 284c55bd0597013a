# tsmpc image: the whole project built on Debian 12 (bookworm) with the project's own dependency
# script, the binaries on PATH, the deployment files in /opt/tsmpc/deploy.
#   docker build -f deploy/Dockerfile -t tsmpc:latest .        (context: the repository root)
#   docker compose -f deploy/compose.yaml up [--profile standby]
# deploy/compose.yaml runs every service from this image with network_mode: host and ipc: host
# (Fast DDS shared memory between containers, see the comment there).
FROM debian:12

ARG DEBIAN_FRONTEND=noninteractive
# Dependencies first (cached layer): exactly the packages scripts/install-deps.sh lists.
COPY scripts/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh && rm -rf /var/lib/apt/lists/* /tmp/install-deps.sh

# Build (Release, no tests or benchmarks in the image) and install every program on PATH.
COPY . /src
RUN cmake -S /src -B /src/build -G Ninja -DCMAKE_BUILD_TYPE=Release \
          -DTSMPC_BUILD_TESTS=OFF -DTSMPC_BUILD_BENCH=OFF \
 && cmake --build /src/build \
 && install -m 0755 /src/build/bin/tsmpc-plant /src/build/bin/tsmpc-estimator \
                    /src/build/bin/tsmpc-mpc-worker /src/build/bin/tsmpc-blender \
                    /src/build/bin/tsmpc-recorder /src/build/bin/tsmpcctl \
                    /src/build/bin/tsmpc-launch /src/build/bin/tsmpc-sim \
                    /src/build/bin/tsmpc-tune /src/build/bin/tsmpc-analyze /usr/local/bin/ \
 && rm -rf /src/build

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
