env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {hotspots: [[0, 2.0, -5.0]]}
