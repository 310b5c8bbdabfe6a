env_id: uav_dispatch/Dispatch-v0
kwargs:
  speeds: -1.0
