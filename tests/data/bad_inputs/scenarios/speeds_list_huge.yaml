env_id: uav_dispatch/Dispatch-v0
kwargs:
  n_uavs: 3
  speeds: [1.0, 1e308, 1.0]
