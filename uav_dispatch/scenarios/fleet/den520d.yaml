# den520d game map, 10 UAVs at random cells, rooms and corridors.
# Incidents at 2,000 demand sites (one exact tree each, cached in the user cache folder).
env_id: uav_dispatch/Fleet-v0
description: den520d game map, 10 UAVs at random cells, 30 incidents
kwargs:
  n_uavs: 10
  speeds: 2.0
  bases: random
  field: {kind: map, map: den520d, oracle_cache: default}
  incidents:
    {rate: 0.1, n_incidents: 30, service_time: 2.0,
     sites: {count: 2000, seed: 0, weights: hotspots}}
  dt: 0.5
  max_cycles: 2000
