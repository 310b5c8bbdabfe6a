# The seed paper's large field: 60x60 cells, 100 obstacles placed uniformly at random (fixed,
# seed 0; the all-pairs table is computed once per process). Eight UAVs, 200 incidents.
env_id: uav_dispatch/Dispatch-v0
description: paper's 60x60 field with 100 uniform obstacles, 8 UAVs, 200 incidents
kwargs:
  n_uavs: 8
  speeds: 2.0
  bases: random
  after_service: return
  field:
    kind: uniform
    params: {height: 60, width: 60, n_obstacles: 100}
    seed: 0
  incidents:
    rate: 0.3
    n_incidents: 200
    service_time: 2.0
    service_distribution: exponential
