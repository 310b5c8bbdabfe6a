# Tiny fleet scenario for tests and CI: 8x8 field, 2 UAVs flying to 6 incidents.
env_id: uav_dispatch/Fleet-v0
description: tiny 8x8 uniform field, 2 UAVs, 6 incidents, continuous velocity actions
kwargs:
  n_uavs: 2
  speeds: [1.0, 1.5]
  field:
    kind: uniform
    params: {height: 8, width: 8, n_obstacles: 8}
    seed: 0
  incidents: {rate: 0.5, n_incidents: 6, service_time: 0.5}
  max_cycles: 200
