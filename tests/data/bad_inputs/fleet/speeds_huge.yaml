env_id: uav_dispatch/Fleet-v0
kwargs:
  speeds: 1e308
