# Remote memory, memory host side: the memory service alone, a Zenoh client of the robot's TLS gateway.
#
#   docker compose -f deploy/remote-memory/docker-compose.memory-host.yml --profile gpu up   # or --profile cpu
#
# Needs deploy/remote-memory/secrets/memory-host/ from make-certs.sh, readable by the image's user
# (uid 10001): see docs/operations.md, "Remote memory". The robot's Prometheus scrapes port 9100.
# Paths are relative to this file's folder.
name: sage-memory

x-memory: &memory
  image: sage:cpu
  build: &memory-build
    context: ../..
    dockerfile: deploy/Dockerfile
    args: { VARIANT: cpu }
  init: true
  restart: unless-stopped
  stop_grace_period: 20s
  command: ["run", "memory"]
  environment: &memory-env
    SAGE_MEMORY__ZENOH__CONFIG_FILE: /etc/sage/tls/zenoh-memory.json5
    SAGE_MEMORY__ZENOH__USER: ${SAGE_MEMORY_USER:-sage-memory}  # make-certs.sh -u
    SAGE_MEMORY__ZENOH__PASSWORD_FILE: /etc/sage/tls/memory.password
    SAGE_MEMORY__ZENOH__MODE: client
    SAGE_MEMORY__INPUT: compressed
    SAGE_MEMORY__ZENOH__SHARED_MEMORY: "false"
    SAGE_MEMORY__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
    SAGE_MEMORY__METRICS_PORT: "9100"
    SAGE_MEMORY__METRICS_HOST: 0.0.0.0  # the published port reaches the container from outside
    SAGE_MEMORY__SNAPSHOT__DIRECTORY: /var/lib/sage/memory
  volumes:
    - ./secrets/memory-host:/etc/sage/tls:ro
    - memory-data:/var/lib/sage/memory
  ports: ["${SAGE_MEMORY_METRICS_PORT:-9100}:9100"]
  healthcheck:
    test: ["CMD", "sage-healthcheck", "memory"]
    interval: 15s
    timeout: 15s
    retries: 4
    start_period: 120s

services:
  memory:
    <<: *memory
    profiles: [cpu]

  memory-gpu:
    <<: *memory
    profiles: [gpu]
    image: sage:cuda
    build:
      <<: *memory-build
      args: { VARIANT: cuda }
    environment:
      <<: *memory-env
      SAGE_MEMORY__DEVICE: "CUDA:0"
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]

volumes:
  memory-data:
