env_id: uav_dispatch/Fleet-v0
kwargs:
  n_uavs: 2:00
