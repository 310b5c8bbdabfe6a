env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: uniform, params: {height: 8, width: 8, n_obstacles: 4}, seed: -111111111111111111111111111111}
