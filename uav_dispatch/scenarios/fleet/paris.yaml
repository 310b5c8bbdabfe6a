# Paris street map, 10 UAVs at depots steering by 16 discrete headings.
# Incidents at 2,000 demand sites (one exact tree each, cached in the user cache folder).
env_id: uav_dispatch/Fleet-v0
description: Paris_1_256 street map, 10 UAVs at depots, Discrete(17) headings, 30 incidents
kwargs:
  n_uavs: 10
  speeds: 2.0
  bases: [[128, 128], [0, 0], [4, 255], [249, 0], [250, 255], [0, 128], [255, 127], [124, 4],
          [127, 252], [191, 66]]
  field: {kind: map, map: Paris_1_256, oracle_cache: default}
  incidents:
    {rate: 0.1, n_incidents: 30, service_time: 2.0,
     sites: {count: 2000, seed: 0, weights: hotspots}}
  action_type: discrete
  arrival_radius: 0.6
  dt: 0.5
  max_cycles: 2000
