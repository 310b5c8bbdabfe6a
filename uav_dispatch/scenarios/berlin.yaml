# Berlin (MovingAI street map, 256x256, buildings are obstacles): 20 UAVs at depots spread over
# the city (farthest-point spread over the streets, from the centre), an incident stream over
# the whole map. The exact oracle plans over the 47,540 free cells without an all-pairs table.
env_id: uav_dispatch/Dispatch-v0
description: Berlin_1_256 street map, 20 UAVs at depots, 200 incidents
kwargs:
  n_uavs: 20
  speeds: 1.0
  bases: [[128, 128], [0, 0], [0, 255], [255, 0], [255, 255], [1, 127], [127, 1], [127, 255],
          [255, 127], [64, 191], [191, 192], [191, 63], [63, 63], [0, 191], [255, 191],
          [65, 126], [126, 65], [0, 64], [63, 254], [64, 0]]
  after_service: return
  field: {kind: map, map: Berlin_1_256}
  incidents:
    rate: 0.15
    n_incidents: 200
    service_time: 2.0
