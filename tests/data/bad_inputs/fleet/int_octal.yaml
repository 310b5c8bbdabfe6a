env_id: uav_dispatch/Fleet-v0
kwargs:
  max_cycles: 0800
