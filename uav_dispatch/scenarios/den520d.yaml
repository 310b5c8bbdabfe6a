# den520d (MovingAI game map from Dragon Age: Origins, 257x256): rooms and corridors where the
# straight line misleads; 10 UAVs at depots spread over the map.
# Incidents at 2,000 demand sites (one exact tree each, cached in the user cache folder).
env_id: uav_dispatch/Dispatch-v0
description: den520d game map, 10 UAVs at depots, 150 incidents
kwargs:
  n_uavs: 10
  speeds: 1.0
  bases: [[119, 127], [1, 245], [214, 6], [215, 240], [72, 9], [232, 123], [9, 131],
          [108, 234], [144, 49], [177, 175]]
  after_service: return
  field: {kind: map, map: den520d, oracle_cache: default}
  incidents:
    rate: 0.08
    n_incidents: 150
    service_time: 2.0
    sites: {count: 2000, seed: 0, weights: hotspots}
