env_id: uav_dispatch/Fleet-v0
kwargs:
  n_neighbors: 10000000000
