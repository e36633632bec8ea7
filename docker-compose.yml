# The SAGE stack in containers: a Zenoh router, the five services, Prometheus and Grafana.
#
#   docker compose up                         # everything on the built-in simulator and the sim backends
#                                             # (.env sets COMPOSE_PROFILES=cpu), no GPU needed
#   docker compose up --scale detector=2      # two detector replicas share the frames
#   COMPOSE_PROFILES=gpu docker compose up    # scorer (BLIP-2), detector (YOLO-E) and memory (TSDF on
#                                             # CUDA:0) on an NVIDIA GPU, weights from ./models, and
#                                             # dcgm-exporter; or set COMPOSE_PROFILES=gpu in .env
#   docker compose run --rm sage search bed   # any `sage` command against the running stack
#
# Grafana on http://127.0.0.1:3000 (dashboard "SAGE"), Prometheus on http://127.0.0.1:9090, the router on
# tcp/127.0.0.1:7447 for `sage ping` and `sage search` from the host. Remote memory offload:
# deploy/remote-memory/. Everything is explained in docs/operations.md.
#
# Access control: the one-shot `secrets` container (`sage secrets`) writes a password per identity and
# the router's config with the stack's ACL (sage.access_control) into the `secrets` volume before the
# router starts; the router asks every link for a user and password, and each container mounts only its
# own folder of that volume (a volume subpath: Docker Engine 26 or newer). docs/operations.md,
# "Access control".
#
# Each service is configured only through SAGE_<SERVICE>__<FIELD> variables (sage.common.config), which
# the health check (`sage-healthcheck SERVICE`, deploy/healthcheck.py) reads as well. No SAGE service pins a
# container name or a host port: replicas are told apart by their instance label (<hostname>-<pid>),
# and Prometheus finds them by service name.
name: sage

x-sage: &sage
  image: sage:cpu
  build: &sage-build
    context: .
    dockerfile: deploy/Dockerfile
    # SAGE_VERSION (from .env) and SAGE_REVISION (`SAGE_REVISION=$(git rev-parse HEAD) docker compose
    # build`) label the image: docker inspect shows which code a container runs.
    args: &sage-build-args
      VARIANT: cpu
      SAGE_VERSION: ${SAGE_VERSION:?set in .env}
      SAGE_REVISION: ${SAGE_REVISION:-unknown}
  init: true
  restart: unless-stopped
  stop_grace_period: 20s
  depends_on:
    zenoh: { condition: service_healthy }
  expose: ["9100"]

x-sage-cuda: &sage-cuda
  <<: *sage
  image: sage:cuda
  build:
    <<: *sage-build
    args:
      <<: *sage-build-args
      VARIANT: cuda
  volumes: ["./models:/models:ro"]
  deploy:
    resources:
      reservations:
        devices:
          - driver: nvidia
            count: 1
            capabilities: [gpu]

x-health: &health
  interval: 15s
  timeout: 15s
  retries: 4
  start_period: 120s

x-scorer-env: &scorer-env
  SAGE_SCORER__ZENOH__MODE: client
  SAGE_SCORER__ZENOH__CONNECT: '["tcp/zenoh:7447"]'
  SAGE_SCORER__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
  SAGE_SCORER__METRICS_PORT: "9100"
  SAGE_SCORER__METRICS_HOST: 0.0.0.0  # Prometheus scrapes from another container
  SAGE_SCORER__ZENOH__USER: scorer
  SAGE_SCORER__ZENOH__PASSWORD_FILE: /etc/sage/secrets/password  # its own folder of the secrets volume

x-detector-env: &detector-env
  SAGE_DETECTOR__ZENOH__MODE: client
  SAGE_DETECTOR__ZENOH__CONNECT: '["tcp/zenoh:7447"]'
  SAGE_DETECTOR__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
  SAGE_DETECTOR__METRICS_PORT: "9100"
  SAGE_DETECTOR__METRICS_HOST: 0.0.0.0  # Prometheus scrapes from another container
  SAGE_DETECTOR__ZENOH__USER: detector
  SAGE_DETECTOR__ZENOH__PASSWORD_FILE: /etc/sage/secrets/password  # its own folder of the secrets volume

# The models of the gpu profile, shared by its services and by models-check, which checks them first.
x-scorer-gpu-models: &scorer-gpu-models
  SAGE_SCORER__BACKEND: blip2
  SAGE_SCORER__BLIP2__MODEL_PATH: /models/blip2-itm-vit-g

x-detector-gpu-models: &detector-gpu-models
  SAGE_DETECTOR__BACKEND: yoloe
  SAGE_DETECTOR__YOLOE__WEIGHTS_PATH: /models/yoloe-11s-seg.pt
  SAGE_DETECTOR__YOLOE__TEXT_EMBEDDINGS_PATH: /models/yoloe-11s-prompts.npz

x-memory-env: &memory-env
  SAGE_MEMORY__ZENOH__MODE: client
  SAGE_MEMORY__ZENOH__CONNECT: '["tcp/zenoh:7447"]'
  SAGE_MEMORY__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
  SAGE_MEMORY__METRICS_PORT: "9100"
  SAGE_MEMORY__METRICS_HOST: 0.0.0.0  # Prometheus scrapes from another container
  SAGE_MEMORY__ZENOH__USER: memory
  SAGE_MEMORY__ZENOH__PASSWORD_FILE: /etc/sage/secrets/password  # its own folder of the secrets volume
  SAGE_MEMORY__SNAPSHOT__DIRECTORY: /var/lib/sage/memory

services:
  # Writes the stack's credentials and the router's config once (kept on later runs), then exits.
  secrets:
    image: sage:cpu
    build: *sage-build
    restart: "no"
    command:
      - secrets
      - /var/lib/sage/secrets
      - --listen
      - tcp/0.0.0.0:7447
      - --router-sees
      - /etc/sage/secrets
    volumes: ["secrets:/var/lib/sage/secrets"]

  zenoh:
    image: eclipse/zenoh:1.10.2
    restart: unless-stopped
    depends_on:
      secrets: { condition: service_completed_successfully }
    # The config is the one `sage secrets` wrote: listen, password dictionary, the stack's ACL. The REST
    # plugin answers the health check only, on the container's loopback.
    command: ["-c", "/etc/sage/secrets/router.json5", "--rest-http-port", "127.0.0.1:8000"]
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: router } }
    ports: ["127.0.0.1:7447:7447"]
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:8000/@/*/router"]
      interval: 5s
      timeout: 3s
      retries: 12

  sim:
    <<: *sage
    command: ["run", "sim"]
    environment:
      SAGE_SIM__ZENOH__MODE: client
      SAGE_SIM__ZENOH__CONNECT: '["tcp/zenoh:7447"]'
      SAGE_SIM__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
      SAGE_SIM__METRICS_PORT: "9100"
      SAGE_SIM__METRICS_HOST: 0.0.0.0  # Prometheus scrapes from another container
      SAGE_SIM__ZENOH__USER: sim
      SAGE_SIM__ZENOH__PASSWORD_FILE: /etc/sage/secrets/password  # its own folder of the secrets volume
      SAGE_SIM__SCENE_SEED: ${SAGE_SCENE_SEED:-1}
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: sim } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "sim"] }

  coordinator:
    <<: *sage
    command: ["run", "coordinator"]
    environment:
      SAGE_COORDINATOR__ZENOH__MODE: client
      SAGE_COORDINATOR__ZENOH__CONNECT: '["tcp/zenoh:7447"]'
      SAGE_COORDINATOR__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
      SAGE_COORDINATOR__METRICS_PORT: "9100"
      SAGE_COORDINATOR__METRICS_HOST: 0.0.0.0  # Prometheus scrapes from another container
      SAGE_COORDINATOR__ZENOH__USER: coordinator
      SAGE_COORDINATOR__ZENOH__PASSWORD_FILE: /etc/sage/secrets/password  # its own folder of the secrets volume
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: coordinator } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "coordinator"] }

  # -- profile cpu: the perception services on their sim backends (the default config) ---------------
  scorer:
    <<: *sage
    profiles: [cpu]
    command: ["run", "scorer"]
    environment: *scorer-env
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: scorer } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "scorer"] }

  detector:
    <<: *sage
    profiles: [cpu]
    command: ["run", "detector"]
    environment: *detector-env
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: detector } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "detector"] }

  memory:
    <<: *sage
    profiles: [cpu]
    command: ["run", "memory"]
    environment: *memory-env
    volumes:
      - memory-data:/var/lib/sage/memory
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: memory } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "memory"] }

  # -- profile gpu: the real models on an NVIDIA GPU ------------------------------------------------
  # Each joins the network under the plain service name as well, so Prometheus (and anyone else) finds
  # it as `scorer`, `detector` or `memory` whichever profile runs.
  # models-check runs `sage models check` on the gpu profile's model config first: without ./models it
  # exits 5 with one line per missing model and the command that gets it, and the heavy services below
  # are not started at all (instead of restarting a failing scorer forever).
  models-check:
    <<: *sage-cuda
    profiles: [gpu]
    restart: "no"
    command: ["models", "check", "--configured"]
    environment:
      <<: [*scorer-gpu-models, *detector-gpu-models]

  scorer-gpu:
    <<: *sage-cuda
    profiles: [gpu]
    command: ["run", "scorer"]
    depends_on: &after-models-check
      zenoh: { condition: service_healthy }
      models-check: { condition: service_completed_successfully }
    environment:
      <<: [*scorer-env, *scorer-gpu-models]
      SAGE_SCORER__DEVICE: cuda
    volumes:
      - ./models:/models:ro
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: scorer } }
    networks: { default: { aliases: [scorer] } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "scorer"] }

  detector-gpu:
    <<: *sage-cuda
    profiles: [gpu]
    command: ["run", "detector"]
    depends_on: *after-models-check
    environment:
      <<: [*detector-env, *detector-gpu-models]
      SAGE_DETECTOR__DEVICE: cuda
    volumes:
      - ./models:/models:ro
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: detector } }
    networks: { default: { aliases: [detector] } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "detector"] }

  memory-gpu:
    <<: *sage-cuda
    profiles: [gpu]
    command: ["run", "memory"]
    environment:
      <<: *memory-env
      SAGE_MEMORY__DEVICE: "CUDA:0"
    volumes:
      - ./models:/models:ro
      - memory-data:/var/lib/sage/memory
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: memory } }
    networks: { default: { aliases: [memory] } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "memory"] }

  # -- profile ros2: the robot side of a ROS 2 robot (docs/robot.md) -------------------------------------
  # The bridge reads the robot's topics and drives Nav2 in the simulator's place:
  #   COMPOSE_PROFILES=gpu,ros2 docker compose up --scale sim=0
  # with the robot's Zenoh (rmw_zenoh's router or zenoh-bridge-ros2dds) connected to this router.
  # Profile ros2-double adds the ROS 2 robot double, the simulator published as such a robot, to try it
  # without one: COMPOSE_PROFILES=cpu,ros2,ros2-double SAGE_ROS2_TRUTH=true docker compose up --scale sim=0
  # (profile cpu's sim sensor models need the double's instance-id images, which the bridge forwards only
  # with truth on; a real robot sends none, and the gpu profile's models need none).
  ros2-bridge:
    <<: *sage
    profiles: [ros2]
    command: ["run", "ros2-bridge"]
    environment:
      SAGE_ROS2_BRIDGE__ZENOH__MODE: client
      SAGE_ROS2_BRIDGE__ZENOH__CONNECT: '["tcp/zenoh:7447"]'
      SAGE_ROS2_BRIDGE__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
      SAGE_ROS2_BRIDGE__METRICS_PORT: "9100"
      SAGE_ROS2_BRIDGE__METRICS_HOST: 0.0.0.0  # Prometheus scrapes from another container
      SAGE_ROS2_BRIDGE__ROS__CONVENTION: ${SAGE_ROS2_CONVENTION:-rmw_zenoh}
      SAGE_ROS2_BRIDGE__ROS__DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
      SAGE_ROS2_BRIDGE__TRUTH: ${SAGE_ROS2_TRUTH:-false}
      SAGE_ROS2_BRIDGE__ZENOH__USER: ros2-bridge
      SAGE_ROS2_BRIDGE__ZENOH__PASSWORD_FILE: /etc/sage/secrets/password  # its own folder of the secrets volume
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: ros2-bridge } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "ros2-bridge"] }

  robot-double:
    <<: *sage
    profiles: [ros2-double]
    command: ["run", "robot-double"]
    environment:
      SAGE_ROBOT_DOUBLE__ZENOH__MODE: client
      SAGE_ROBOT_DOUBLE__ZENOH__CONNECT: '["tcp/zenoh:7447"]'
      SAGE_ROBOT_DOUBLE__ROBOT_ID: ${SAGE_ROBOT_ID:-robot0}
      SAGE_ROBOT_DOUBLE__METRICS_PORT: "9100"
      SAGE_ROBOT_DOUBLE__METRICS_HOST: 0.0.0.0  # Prometheus scrapes from another container
      SAGE_ROBOT_DOUBLE__SCENE_SEED: ${SAGE_SCENE_SEED:-1}
      SAGE_ROBOT_DOUBLE__ROS__CONVENTION: ${SAGE_ROS2_CONVENTION:-rmw_zenoh}
      SAGE_ROBOT_DOUBLE__ROS__DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
      SAGE_ROBOT_DOUBLE__ZENOH__USER: robot-double
      SAGE_ROBOT_DOUBLE__ZENOH__PASSWORD_FILE: /etc/sage/secrets/password  # its own folder of the secrets volume
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: robot-double } }
    healthcheck: { <<: *health, test: ["CMD", "sage-healthcheck", "robot-double"] }

  # -- the command line: `docker compose run --rm sage COMMAND ...` (search, cancel, ping, view, ...) ---
  # In a profile of its own, so `up` does not start it; `run` starts it whatever the profiles.
  sage:
    image: sage:cpu
    build: *sage-build
    profiles: [cli]
    init: true
    depends_on:
      zenoh: { condition: service_healthy }
    environment:
      SAGE_CONNECT: tcp/zenoh:7447
      SAGE_ROBOT: ${SAGE_ROBOT_ID:-robot0}
      SAGE_ZENOH_USER: operator  # people and their tools: memory/{clear,save,load}, search/*
      SAGE_ZENOH_PASSWORD_FILE: /etc/sage/secrets/password
    volumes:
      - { type: volume, source: secrets, target: /etc/sage/secrets, read_only: true, volume: { subpath: operator } }
    command: ["ping"]

  # -- profile gpu: the GPU's own figures (memory, utilisation, power) for the dashboard's GPU row ----
  dcgm-exporter:
    image: nvcr.io/nvidia/k8s/dcgm-exporter:3.3.7-3.5.0-ubuntu22.04
    profiles: [gpu]
    restart: unless-stopped
    expose: ["9400"]
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: all
              capabilities: [gpu]

  # -- observability ----------------------------------------------------------------------------------
  prometheus:
    image: prom/prometheus:v2.53.0
    restart: unless-stopped
    command:
      - --config.file=/etc/prometheus/prometheus.yml
      - --storage.tsdb.path=/prometheus
      - --storage.tsdb.retention.time=15d
    volumes:
      - ./deploy/prometheus:/etc/prometheus:ro
      - prometheus-data:/prometheus
    ports: ["127.0.0.1:9090:9090"]
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:9090/-/ready"]
      interval: 10s
      timeout: 5s
      retries: 6

  grafana:
    image: grafana/grafana:11.1.0
    restart: unless-stopped
    depends_on:
      prometheus: { condition: service_healthy }
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_USERS_ALLOW_SIGN_UP: "false"
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /etc/grafana/provisioning/dashboards/sage-overview.json
    volumes:
      - ./deploy/grafana/provisioning:/etc/grafana/provisioning:ro
      - grafana-data:/var/lib/grafana
    ports: ["127.0.0.1:3000:3000"]
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:3000/api/health"]
      interval: 10s
      timeout: 5s
      retries: 6

volumes:
  secrets:  # written by the secrets container: a folder per identity, and the router's
  memory-data:
  prometheus-data:
  grafana-data:
