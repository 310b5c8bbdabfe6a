env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: uniform, params: {height: 100000, width: 100000, n_obstacles: 0}}
