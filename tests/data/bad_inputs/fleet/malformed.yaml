env_id: uav_dispatch/Fleet-v0
kwargs:
  dt: {0.5
