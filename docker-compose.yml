# The SAGE stack: a Zenoh router and every service as its own container, all on the sim backends.
# `docker compose up` runs it on any machine with Docker; see docs/operations.md.
name: sage

x-service: &service
  image: sage:latest
  build:
    context: .
    dockerfile: deploy/Dockerfile
  restart: unless-stopped
  depends_on: [zenoh]

services:
  zenoh:
    image: eclipse/zenoh:1.10.2
    command: ["--cfg", "scouting/multicast/enabled:false", "--cfg", "listen/endpoints:[\"tcp/0.0.0.0:7447\"]"]
    ports: ["7447:7447"]

  sim:
    <<: *service
    command: ["run", "sim", "--mode", "client", "--connect", "tcp/zenoh:7447", "--set", "metrics_port=9100"]
