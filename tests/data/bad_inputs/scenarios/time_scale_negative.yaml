env_id: uav_dispatch/Dispatch-v0
kwargs:
  time_scale: -2
