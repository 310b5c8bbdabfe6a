env_id: uav_dispatch/Fleet-v0
kwargs:
  field: {kind: uniform, params: {height: 10, width: 10, n_obstacles: 10}, seed: 0}
  dt: 1.0e-12
