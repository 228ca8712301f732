# syntax=docker/dockerfile:1
# okrobot server image (Debian bookworm), two stages. scripts/container-test builds it, starts the
# server and the simulator from it and smoke-tests them (podman here; docker where present).
#   build:   scripts/packages.txt (compilers, every -dev package), compiles okrobot, checks
#            scripts/runtime-packages.txt against the binary, strips it.
#   runtime: scripts/runtime-packages.txt only (plus scripts/runtime-packages-torch.txt when built
#            with the torch backend), the binary, config/, the web app; user okrobot (uid 10001),
#            data in the /data volume, a HEALTHCHECK.
# Build from the repository root: podman build --format docker -f docker/Dockerfile -t okrobot .
# (--format docker keeps the HEALTHCHECK; OCI images cannot carry one.)
# The torch perception backend is left out by default: LibTorch's runtime closure is ~785 MiB and
# would put the image far over its 400 MB budget. --build-arg OKROBOT_WITH_TORCH=ON builds it in
# (and installs scripts/runtime-packages-torch.txt too): a ~1.2 GB image for real homes.
ARG OKROBOT_WITH_TORCH=OFF

FROM debian:bookworm AS build
ARG OKROBOT_WITH_TORCH
COPY scripts/packages.txt /tmp/packages.txt
# Without the torch backend, LibTorch and python3-torch (the tests' model generator) stay out.
RUN apt-get update \
 && sed -e 's/#.*//' -e '/^\s*$/d' /tmp/packages.txt \
    | if [ "$OKROBOT_WITH_TORCH" = ON ]; then cat; else grep -v -x -e 'libtorch-dev' -e 'python3-torch'; fi \
    | DEBIAN_FRONTEND=noninteractive xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
# ccache's directory is a build cache mount: a rebuild after a source change recompiles only what
# changed. CCACHE_BASEDIR as in scripts/build, and the build folder at the same place relative to the
# sources (/src/build, as build/ in a checkout), so a host's ccache lent to the build at /host-ccache
# (scripts/container-test does: `podman build -v <its ccache dir>:/host-ccache`) gives hits too.
RUN --mount=type=cache,target=/ccache \
    export CCACHE_DIR=/ccache CCACHE_BASEDIR=/src CCACHE_NOHASHDIR=1 \
 && if [ -d /host-ccache ] && [ -w /host-ccache ]; then export CCACHE_DIR=/host-ccache; fi \
 && cmake -S . -B /src/build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOKROBOT_TESTS=OFF \
          -DOKROBOT_WITH_TORCH=$OKROBOT_WITH_TORCH \
 && cmake --build /src/build --target okrobot \
 && ccache -s | head -4
# The runtime stage installs scripts/runtime-packages.txt and nothing else: prove it covers every
# library the binary links or dlopen()s before anything is copied there. Then drop the debug
# information (about 85% of the file) and take the web app's built output (web/dist: scripts/build
# makes it; an image without it would serve a page whose scripts are missing).
RUN lists="--list scripts/runtime-packages.txt" \
 && if [ "$OKROBOT_WITH_TORCH" = ON ]; then lists="$lists --list scripts/runtime-packages-torch.txt"; fi \
 && python3 tests/packaging/check_runtime_packages.py --verbose $lists /src/build/bin/okrobot \
 && mkdir -p /out \
 && strip --strip-unneeded -o /out/okrobot /src/build/bin/okrobot \
 && { [ -f web/dist/index.html ] || { echo "web/dist is missing: run scripts/build (or node web/build.mjs) first" >&2; exit 1; }; } \
 && cp -r web/dist /out/web

FROM debian:bookworm-slim AS runtime
ARG OKROBOT_WITH_TORCH
COPY scripts/runtime-packages.txt scripts/runtime-packages-torch.txt /tmp/
RUN apt-get update \
 && { cat /tmp/runtime-packages.txt; if [ "$OKROBOT_WITH_TORCH" = ON ]; then cat /tmp/runtime-packages-torch.txt; fi; } \
    | sed -e 's/#.*//' -e '/^\s*$/d' \
    | DEBIAN_FRONTEND=noninteractive xargs apt-get install -y --no-install-recommends \
 && apt-get clean \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/log/apt /var/log/dpkg.log /tmp/runtime-packages*.txt \
 && useradd --system --uid 10001 --user-group --home-dir /data --no-create-home --shell /usr/sbin/nologin okrobot \
 && install -d -o okrobot -g okrobot -m 0750 /data
COPY --from=build /out/okrobot /usr/local/bin/okrobot
COPY config /etc/okrobot
COPY config/stretch.urdf /usr/share/okrobot/stretch.urdf
COPY --from=build /out/web /usr/share/okrobot/web
COPY docker/healthcheck /usr/local/bin/okrobot-healthcheck
# Nothing the binary loads may be missing here (the dlopen()ed Cyclone DDS included).
RUN ! ldd /usr/local/bin/okrobot /usr/lib/*/libddsc.so.0* | grep 'not found' \
 && okrobot --help >/dev/null
ENV OKROBOT_URDF=/usr/share/okrobot/stretch.urdf
USER okrobot
WORKDIR /data
VOLUME /data
EXPOSE 8080
# `serve` answers GET /healthz on the port it wrote to /data/server.json; `sim` is healthy while it runs.
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 CMD ["/usr/local/bin/okrobot-healthcheck"]
ENTRYPOINT ["okrobot"]
# Listening beyond loopback requires a token: pass one with --set auth.tokens=[...].
CMD ["serve", "--config", "/etc/okrobot/okrobot.yaml", "--data", "/data", "--listen", "0.0.0.0:8080", \
     "--set", "server.web_root=/usr/share/okrobot/web"]
