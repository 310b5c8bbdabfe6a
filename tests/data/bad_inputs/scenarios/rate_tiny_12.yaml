env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {rate: 1e-300}
