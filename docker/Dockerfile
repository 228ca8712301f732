# okrobot server image (Debian bookworm). Not buildable on the development machines (no Docker
# engine there): keep the package list in step with scripts/packages.txt, which it installs as is.
FROM debian:bookworm AS build
COPY scripts/packages.txt /tmp/packages.txt
RUN apt-get update \
 && sed -e 's/#.*//' -e '/^\s*$/d' /tmp/packages.txt | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOKROBOT_TESTS=OFF \
 && cmake --build build --target okrobot

FROM debian:bookworm
COPY scripts/packages.txt /tmp/packages.txt
# Runtime: the same list (the -dev packages pull the shared libraries the binary links).
RUN apt-get update \
 && sed -e 's/#.*//' -e '/^\s*$/d' /tmp/packages.txt | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/bin/okrobot /usr/local/bin/okrobot
COPY config /etc/okrobot
COPY config/stretch.urdf /usr/share/okrobot/stretch.urdf
COPY web /usr/share/okrobot/web
VOLUME /data
EXPOSE 8080
ENTRYPOINT ["okrobot"]
# Listening beyond loopback requires a token: pass one with --set auth.tokens=[...].
CMD ["serve", "--config", "/etc/okrobot/okrobot.yaml", "--data", "/data", "--listen", "0.0.0.0:8080", \
     "--set", "server.web_root=/usr/share/okrobot/web"]
