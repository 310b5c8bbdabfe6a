env_id: uav_dispatch/Fleet-v0
kwargs:
  reward_scale: 2.0
