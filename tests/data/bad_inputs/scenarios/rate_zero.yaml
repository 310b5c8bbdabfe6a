env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {rate: 0}
