env_id: uav_dispatch/Dispatch-v0
kwargs:
  drop_penalty: 1.0e+300
