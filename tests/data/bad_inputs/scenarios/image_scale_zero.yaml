env_id: uav_dispatch/Dispatch-v0
kwargs:
  image_scale: 0
