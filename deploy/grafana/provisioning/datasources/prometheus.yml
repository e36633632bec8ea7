# Grafana datasource: the stack's Prometheus (docker-compose.yml service `prometheus`). The dashboards
# name it by its uid, so renaming it here does not break them.
apiVersion: 1
datasources:
  - name: Prometheus
    uid: sage-prometheus
    type: prometheus
    access: proxy
    url: http://prometheus:9090
    isDefault: true
    editable: false
    jsonData:
      timeInterval: 5s
