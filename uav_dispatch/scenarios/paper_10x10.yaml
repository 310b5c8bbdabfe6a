# The seed paper's small field: 10x10 cells, 20 obstacles placed uniformly at random (fixed,
# seed 0). Three UAVs at random bases; arrivals fast enough that UAVs are often busy.
env_id: uav_dispatch/Dispatch-v0
description: paper's 10x10 field with 20 uniform obstacles, 3 UAVs, 50 incidents
kwargs:
  n_uavs: 3
  speeds: 1.0
  bases: random
  after_service: return
  field:
    kind: uniform
    params: {height: 10, width: 10, n_obstacles: 20}
    seed: 0
  incidents:
    rate: 0.2
    n_incidents: 50
    service_time: 1.0
