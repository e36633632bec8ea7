service: router
description: >-
  Zenoh router hub for a stack without zenohd. It has only the common settings; its defaults differ:
  zenoh.mode router and zenoh.listen ["tcp/127.0.0.1:7447"] (clients connect there).
inputs: []
outputs: []
queryables: []
config: {}
