env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {hotspots: [7]}
