# Berlin (MovingAI street map, 256x256, buildings are obstacles): 20 UAVs at depots spread over
# the city (farthest-point spread over the streets, from the centre), incidents at 2,000 demand
# sites (one exact tree each, cached in the user cache folder: Dispatch-Berlin-v1); the v0 id
# keeps incidents anywhere, planned by the exact search over the 47,540 free cells.
env_id: uav_dispatch/Dispatch-v0
description: Berlin_1_256 street map, 20 UAVs at depots, 200 incidents
kwargs:
  n_uavs: 20
  speeds: 1.0
  bases: [[128, 128], [0, 0], [0, 255], [255, 0], [255, 255], [1, 127], [127, 1], [127, 255],
          [255, 127], [64, 191], [191, 192], [191, 63], [63, 63], [0, 191], [255, 191],
          [65, 126], [126, 65], [0, 64], [63, 254], [64, 0]]
  after_service: return
  field: {kind: map, map: Berlin_1_256, oracle_cache: default}
  incidents:
    rate: 0.15
    n_incidents: 200
    service_time: 2.0
    sites: {count: 2000, seed: 0, weights: hotspots}
