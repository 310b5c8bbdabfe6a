env_id: uav_dispatch/Dispatch-v0
kwargs:
  patch_size: 5
