env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: uniform, params: {height: 10, width: 10, n_obstacles: 10}, seed: 0}
  incidents: {hotspots: [[[50, 50], 2.0, 5.0]]}
