# Berlin street map, 20 UAVs flying from depots spread over the city (continuous velocity).
# Incidents at 2,000 demand sites (one exact tree each, cached in the user cache folder).
env_id: uav_dispatch/Fleet-v0
description: Berlin_1_256 street map, 20 UAVs at depots, 40 incidents
kwargs:
  n_uavs: 20
  speeds: 2.0
  bases: [[128, 128], [0, 0], [0, 255], [255, 0], [255, 255], [1, 127], [127, 1], [127, 255],
          [255, 127], [64, 191], [191, 192], [191, 63], [63, 63], [0, 191], [255, 191],
          [65, 126], [126, 65], [0, 64], [63, 254], [64, 0]]
  field: {kind: map, map: Berlin_1_256, oracle_cache: default}
  incidents:
    {rate: 0.2, n_incidents: 40, service_time: 2.0,
     sites: {count: 2000, seed: 0, weights: hotspots}}
  dt: 0.5
  max_cycles: 2000
