service: router
description: Zenoh router hub for a stack without zenohd (mode router, listens on tcp/127.0.0.1:7447 by default).
inputs: []
outputs: []
queryables:
  - key: sage/<robot>/health/router/<instance>
    request: sage.Empty
    reply: sage.ServiceHealth
config:
  zenoh.mode: {default: router}
  zenoh.listen: {default: ["tcp/127.0.0.1:7447"], description: endpoints clients connect to}
  metrics_port: {default: 0, description: Prometheus port (0 picks a free one)}
