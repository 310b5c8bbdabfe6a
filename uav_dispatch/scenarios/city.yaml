# City blocks with streets (a fixed city-generator field): straight-line distance is
# misleading across blocks, the planner's paths follow the streets. Six UAVs of two speeds.
env_id: uav_dispatch/Dispatch-v0
description: 48x48 city-block field, 6 UAVs of two speeds, 150 incidents
kwargs:
  n_uavs: 6
  speeds: [1.0, 1.0, 1.0, 1.5, 1.5, 1.5]
  bases: random
  after_service: return
  field:
    kind: city
    params: {height: 48, width: 48, block_size: 8, street_width: 2}
    seed: 1
  incidents:
    rate: 0.25
    n_incidents: 150
    service_time: 1.5
    service_distribution: uniform
