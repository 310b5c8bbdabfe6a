env_id: uav_dispatch/Dispatch-v0
kwarg:
  n_uavs: 3
