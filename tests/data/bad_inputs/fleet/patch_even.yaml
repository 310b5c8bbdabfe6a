env_id: uav_dispatch/Fleet-v0
kwargs:
  patch_size: 4
