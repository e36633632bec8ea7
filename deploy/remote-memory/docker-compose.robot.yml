# Remote memory, robot side: an override of docker-compose.yml that adds the TLS gateway for a memory on
# another machine and starts no local memory.
#
#   docker compose -f docker-compose.yml -f deploy/remote-memory/docker-compose.robot.yml --profile cpu up
#
# Needs deploy/remote-memory/secrets/robot/ from make-certs.sh (docs/operations.md, "Remote memory").
# Paths are relative to the project folder (the folder of the first file, docker-compose.yml).
services:
  # `sage secrets` also renders the gateway's config: make-certs.sh's, plus the credentials with which
  # the gateway logs in to the stack's router (as the memory).
  secrets:
    command:
      - secrets
      - /var/lib/sage/secrets
      - --listen
      - tcp/0.0.0.0:7447
      - --router-sees
      - /etc/sage/secrets
      - --gateway-template
      - /etc/sage/gateway-template.json5
    # The file alone (mode 644): make-certs.sh's robot/ folder is mode 700, closed to the sage user.
    volumes: ["./deploy/remote-memory/secrets/robot/zenoh-gateway.json5:/etc/sage/gateway-template.json5:ro"]

  zenoh-gateway:
    image: eclipse/zenoh:1.10.2
    restart: unless-stopped
    command: ["-c", "/etc/sage/secrets/zenoh-gateway.json5", "--rest-http-port", "127.0.0.1:8000"]
    volumes:
      - ./deploy/remote-memory/secrets/robot:/etc/sage/tls:ro  # certificate, key, the memory host's password
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: gateway } }
    ports: ["${SAGE_GATEWAY_PORT:-7448}:7448"]
    depends_on:
      zenoh: { condition: service_healthy }
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:8000/@/*/router"]
      interval: 5s
      timeout: 3s
      retries: 12

  # Frames for the remote memory travel compressed (lossless depth) at the memory's own rate, about a
  # fifth of the raw 10 Hz stream's bandwidth (docs/operations.md, "Remote memory").
  sim:
    environment:
      SAGE_SIM__COMPRESSED_RATE_HZ: "2"

  # The memory runs on the memory host (docker-compose.memory-host.yml): no profile starts it here.
  memory:
    profiles: !override [local-memory]
  memory-gpu:
    profiles: !override [local-memory]
