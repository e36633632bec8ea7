# Grafana dashboard provider: every *.json in this folder, in the folder "SAGE" of the Grafana UI.
apiVersion: 1
providers:
  - name: sage
    folder: SAGE
    type: file
    disableDeletion: true
    allowUiUpdates: false
    options:
      path: /etc/grafana/provisioning/dashboards
