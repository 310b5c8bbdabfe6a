# The benchmark scenario (baselines/bench_fleet.py): the seed paper's 60x60 field with 100
# uniform obstacles (fixed, seed 0), 10 UAVs at speed 2, 200 incidents.
env_id: uav_dispatch/Fleet-v0
description: paper's 60x60 field, 10 UAVs flying at speed 2 to 200 incidents
kwargs:
  n_uavs: 10
  speeds: 2.0
  field:
    kind: uniform
    params: {height: 60, width: 60, n_obstacles: 100}
    seed: 0
  incidents: {rate: 0.5, n_incidents: 200, service_time: 2.0, service_distribution: exponential}
  dt: 0.5
  max_cycles: 1000
  patch_size: 7
  n_neighbors: 3
