env_id: uav_dispatch/Dispatch-v0
kwargs:
  reward_scale: 1.0e+308
