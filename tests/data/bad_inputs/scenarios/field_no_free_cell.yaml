env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: uniform, params: {height: 3, width: 3, n_obstacles: 9}}
