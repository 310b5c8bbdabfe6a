env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: uniform, params: {height: 5, width: 5, obstacles: 1}}
