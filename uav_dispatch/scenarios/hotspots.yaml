# A busy hotspot in the north-west corner draws about 60 % of the incidents; the rest are
# spread over the field. Greedy (oracle) dispatch sends whichever UAV arrives first, often
# pulling the hotspot's UAVs away to far incidents; a policy that anticipates the hotspot can
# keep UAVs near it and do better. Bases are fixed and spread out. Used for training.
env_id: uav_dispatch/Dispatch-v0
description: 30x30 field, a busy hotspot region, 5 UAVs at fixed bases, 150 incidents
kwargs:
  n_uavs: 5
  speeds: 1.0
  bases: [[5, 5], [5, 24], [15, 15], [24, 5], [24, 24]]
  after_service: return
  field:
    kind: clustered
    params: {height: 30, width: 30, n_obstacles: 90}
    seed: 2
  incidents:
    rate: 0.35
    n_incidents: 150
    service_time: 1.0
    hotspots:
      - {cell: [6, 6], radius: 4.0, weight: 25.0}
    background_weight: 1.0
