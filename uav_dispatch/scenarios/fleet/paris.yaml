# Paris street map, 10 UAVs at depots steering by 16 discrete headings.
env_id: uav_dispatch/Fleet-v0
description: Paris_1_256 street map, 10 UAVs at depots, Discrete(17) headings, 30 incidents
kwargs:
  n_uavs: 10
  speeds: 2.0
  bases: [[128, 128], [0, 0], [4, 255], [249, 0], [250, 255], [0, 128], [255, 127], [124, 4],
          [127, 252], [191, 66]]
  field: {kind: map, map: Paris_1_256}
  incidents: {rate: 0.1, n_incidents: 30, service_time: 2.0}
  action_type: discrete
  arrival_radius: 0.6
  dt: 0.5
  max_cycles: 2000
