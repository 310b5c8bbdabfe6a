# A map path that is a device: refused before opening (it would never end).
env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: movingai, path: /dev/zero}
