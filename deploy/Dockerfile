# tsmpc image on Debian 12 (bookworm), in stages:
#   build             the project built with the project's own dependency script (compilers, -dev packages)
#   runtime-base      the shared libraries the programs load (install-deps.sh --runtime) and deploy/
#   runtime           runtime-base + the programs of `build` (the default target: from source)
#   runtime-prebuilt  runtime-base + programs already built on a Debian 12 host, from the context's
#                     bin/ (scripts/container-image.sh --from-build BUILD_DIR stages that context)
#   podman build -f deploy/Dockerfile -t tsmpc:latest .     (or docker build; context: the repository root)
#   build/bin/tsmpc-launch up --engine docker|podman [--profile standby]   (docs/launch.md)
# With --target runtime-prebuilt the build stage is skipped (buildah's --skip-unused-stages, on by
# default in podman 4.3; BuildKit skips unused stages too; Docker's legacy builder, which runs
# every stage, would fail on runtime-prebuilt's COPY bin/ in the source context). deploy/compose.yaml runs every service
# from this image with network_mode: host and ipc: host (Fast DDS shared memory between
# containers, see the comment there). docs/launch.md has the three ways to run the compose file
# (native, podman, docker).
FROM debian:12 AS build

ARG DEBIAN_FRONTEND=noninteractive
# Dependencies first (cached layer): exactly the packages scripts/install-deps.sh lists.
COPY scripts/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh && rm -rf /var/lib/apt/lists/*

# Build (Release, no tests or benchmarks) and stage every program in /out/bin. Parallel jobs:
# ninja's default unless --build-arg TSMPC_BUILD_JOBS=N (a shared machine).
ARG TSMPC_BUILD_JOBS=
COPY . /src
RUN cmake -S /src -B /src/build -G Ninja -DCMAKE_BUILD_TYPE=Release \
          -DTSMPC_BUILD_TESTS=OFF -DTSMPC_BUILD_BENCH=OFF \
 && cmake --build /src/build ${TSMPC_BUILD_JOBS:+-j "$TSMPC_BUILD_JOBS"} \
 && bash /src/scripts/stage-programs.sh /src/build /out/bin

FROM debian:12 AS runtime-base

ARG DEBIAN_FRONTEND=noninteractive
COPY scripts/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh --runtime && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /tmp/install-deps.sh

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

# Programs built on the host (Debian 12, the same library versions as runtime-base): the
# context is bin/ (stripped), deploy/ and scripts/install-deps.sh only.
FROM runtime-base AS runtime-prebuilt
COPY bin/ /usr/local/bin/

# Last, so that a build without --target gives it: the programs built from source here.
FROM runtime-base AS runtime
COPY --from=build /out/bin/ /usr/local/bin/
