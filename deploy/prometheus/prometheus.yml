# Prometheus for the SAGE stack (docker-compose.yml mounts this folder at /etc/prometheus).
#
# Every service serves its metrics on port 9100 of its own container. Replicas (`--scale detector=2`)
# are found by service name: Docker's DNS answers one A record per container. honor_labels keeps the
# services' own `service` and `instance` labels (instance = <hostname>-<pid>, one per replica) instead
# of Prometheus's target labels; series that carry none of their own (the process_* collector) get the
# DNS name as `service` and the target address as `instance`.
global:
  scrape_interval: 5s
  scrape_timeout: 4s
  evaluation_interval: 15s

scrape_configs:
  - job_name: sage
    honor_labels: true
    dns_sd_configs:
      - names: [sim, scorer, detector, memory, coordinator]
        type: A
        port: 9100
        refresh_interval: 10s
    relabel_configs:
      - source_labels: [__meta_dns_name]
        target_label: service
      - source_labels: [__address__]
        target_label: address

  # The GPU's own figures (profile gpu): dcgm-exporter, one series per GPU. No record (profile cpu)
  # means no target, not an error.
  - job_name: dcgm
    dns_sd_configs:
      - names: [dcgm-exporter]
        type: A
        port: 9400
        refresh_interval: 30s

  # Services outside the compose network, such as a memory on another machine
  # (deploy/remote-memory/): one file per host in targets/, see targets/remote-memory.yml.example.
  - job_name: sage-remote
    honor_labels: true
    file_sd_configs:
      - files: [targets/*.yml]  # relative to this file
        refresh_interval: 30s
    relabel_configs:
      - source_labels: [__address__]
        target_label: address

  - job_name: prometheus
    static_configs:
      - targets: ["localhost:9090"]
