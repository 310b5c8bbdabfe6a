env_id: uav_dispatch/Dispatch-v0
kwargs:
  n_uavs: 95
  field: {kind: uniform, params: {height: 10, width: 10, n_obstacles: 10}, seed: 0}
