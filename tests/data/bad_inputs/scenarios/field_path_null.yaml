env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: movingai, path: /dev/null}
