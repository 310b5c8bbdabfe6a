# Tiny scenario for tests and CI: 8x8 field, 2 UAVs, 10 incidents (runs in milliseconds).
env_id: uav_dispatch/Dispatch-v0
description: tiny 8x8 uniform field, 2 UAVs, 10 incidents (tests and CI)
kwargs:
  n_uavs: 2
  speeds: [1.0, 1.5]
  field:
    kind: uniform
    params: {height: 8, width: 8, n_obstacles: 8}
    seed: 0
  incidents:
    rate: 0.3
    n_incidents: 10
    service_time: 0.5
