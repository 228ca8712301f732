# Server + simulated Stretch on one DDS domain, both from the image docker/Dockerfile builds.
#   OKROBOT_TOKEN=$(openssl rand -hex 16) podman-compose -f docker/compose.yaml up -d   (or docker compose)
#   curl -H "Authorization: Bearer $OKROBOT_TOKEN" localhost:8080/api/v1/robot
# OKROBOT_PORT (8080) and OKROBOT_DOMAIN (42) move the port and the DDS domain; OKROBOT_WITH_TORCH=ON
# builds the image with the torch perception backend (about 1.1 GB instead of 209 MB).
# Host networking: Cyclone DDS discovers by multicast, which a bridge network does not carry.
# scripts/container-test runs the same two containers (with its own port and domain) and smoke-tests them.
services:
  sim:
    build: {context: .., dockerfile: docker/Dockerfile, args: {OKROBOT_WITH_TORCH: "${OKROBOT_WITH_TORCH:-OFF}"}}
    image: localhost/okrobot:latest
    command: ["sim", "--seed", "1", "--domain", "${OKROBOT_DOMAIN:-42}"]
    network_mode: host
    restart: unless-stopped
  server:
    build: {context: .., dockerfile: docker/Dockerfile, args: {OKROBOT_WITH_TORCH: "${OKROBOT_WITH_TORCH:-OFF}"}}
    image: localhost/okrobot:latest
    command: ["serve", "--config", "/etc/okrobot/okrobot.yaml", "--data", "/data", "--listen", "0.0.0.0:${OKROBOT_PORT:-8080}",
              "--set", "server.web_root=/usr/share/okrobot/web", "--set", "auth.tokens=[${OKROBOT_TOKEN:?set OKROBOT_TOKEN}]",
              "--set", "robot.link=dds", "--set", "robot.dds_domain=${OKROBOT_DOMAIN:-42}"]
    network_mode: host
    volumes: ["okrobot-data:/data"]
    depends_on: [sim]
    restart: unless-stopped
    # The image's own HEALTHCHECK, spelled out so compose shows it (GET /healthz on the serve port).
    healthcheck:
      test: ["CMD", "/usr/local/bin/okrobot-healthcheck"]
      interval: 10s
      timeout: 3s
      start_period: 20s
      retries: 3
volumes:
  okrobot-data: {}
