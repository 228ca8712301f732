# syntax=docker/dockerfile:1
# okrobot server image (Debian bookworm), two stages. scripts/container-test builds it, starts the
# server and the simulator from it and smoke-tests them (podman here; docker where present).
#   build:   scripts/packages.txt (compilers, every -dev package), compiles okrobot, checks
#            scripts/runtime-packages.txt against the binary, strips it.
#   runtime: scripts/runtime-packages.txt only, the binary, config/, the web app; user okrobot
#            (uid 10001), data in the /data volume, a HEALTHCHECK.
# Build from the repository root: podman build --format docker -f docker/Dockerfile -t okrobot .
# (--format docker keeps the HEALTHCHECK; OCI images cannot carry one.)
FROM debian:bookworm AS build
COPY scripts/packages.txt /tmp/packages.txt
RUN apt-get update \
 && sed -e 's/#.*//' -e '/^\s*$/d' /tmp/packages.txt \
    | DEBIAN_FRONTEND=noninteractive xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
# ccache's directory is a build cache mount: a rebuild after a source change recompiles only what
# changed. CCACHE_BASEDIR as in scripts/build.
RUN --mount=type=cache,target=/ccache \
    export CCACHE_DIR=/ccache CCACHE_BASEDIR=/src CCACHE_NOHASHDIR=1 \
 && cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOKROBOT_TESTS=OFF \
 && cmake --build /build --target okrobot \
 && ccache -s | head -4
# The runtime stage installs scripts/runtime-packages.txt and nothing else: prove it covers every
# library the binary links or dlopen()s before anything is copied there. Then drop the debug
# information (about 85% of the file) and pick the web app's built output if there is one.
RUN python3 tests/packaging/check_runtime_packages.py --verbose /build/bin/okrobot \
 && mkdir -p /out \
 && strip --strip-unneeded -o /out/okrobot /build/bin/okrobot \
 && if [ -f web/dist/index.html ]; then cp -r web/dist /out/web; else cp -r web /out/web; fi \
 && rm -rf /out/web/node_modules

FROM debian:bookworm-slim AS runtime
COPY scripts/runtime-packages.txt /tmp/runtime-packages.txt
RUN apt-get update \
 && sed -e 's/#.*//' -e '/^\s*$/d' /tmp/runtime-packages.txt \
    | DEBIAN_FRONTEND=noninteractive xargs apt-get install -y --no-install-recommends \
 && apt-get clean \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/log/apt /var/log/dpkg.log /tmp/runtime-packages.txt \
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
