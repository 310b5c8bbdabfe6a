env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {background_weight: 0}
