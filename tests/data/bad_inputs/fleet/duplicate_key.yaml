env_id: uav_dispatch/Fleet-v0
kwargs:
  dt: 0.5
  max_cycles: 10
  dt: 0.25
