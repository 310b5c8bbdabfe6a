env_id: uav_dispatch/Dispatch-v0
kwargs:
  obstacle_image: true
  image_scale: 100000
