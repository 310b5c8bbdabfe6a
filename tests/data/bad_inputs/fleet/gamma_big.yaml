env_id: uav_dispatch/Fleet-v0
kwargs:
  gamma: 1.5
