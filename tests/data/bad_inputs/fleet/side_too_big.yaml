env_id: uav_dispatch/Fleet-v0
kwargs:
  field: {kind: uniform, params: {height: 1100, width: 2, n_obstacles: 0}}
