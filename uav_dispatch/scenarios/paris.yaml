# Paris (MovingAI street map, 256x256): 30 UAVs waiting at random street cells (new ones every
# episode) that stay where their last incident was.
# Incidents at 2,000 demand sites (one exact tree each, cached in the user cache folder).
env_id: uav_dispatch/Dispatch-v0
description: Paris_1_256 street map, 30 UAVs at random cells that stay after service, 200 incidents
kwargs:
  n_uavs: 30
  speeds: 1.0
  bases: random
  after_service: stay
  field: {kind: map, map: Paris_1_256, oracle_cache: default}
  incidents:
    rate: 0.2
    n_incidents: 200
    service_time: 2.0
    sites: {count: 2000, seed: 0, weights: hotspots}
