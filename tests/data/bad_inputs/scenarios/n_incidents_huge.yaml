env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {n_incidents: 10000000000}
