# Server + simulated Stretch on one DDS domain. `OKROBOT_TOKEN=... docker compose up`.
services:
  sim:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["sim", "--seed", "1", "--domain", "42"]
    network_mode: host
  server:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["serve", "--config", "/etc/okrobot/okrobot.yaml", "--data", "/data", "--listen", "0.0.0.0:8080",
              "--set", "server.web_root=/usr/share/okrobot/web", "--set", "auth.tokens=[${OKROBOT_TOKEN:?set OKROBOT_TOKEN}]",
              "--set", "robot.link=dds", "--set", "robot.dds_domain=42"]
    network_mode: host
    volumes: ["okrobot-data:/data"]
    depends_on: [sim]
volumes:
  okrobot-data: {}
