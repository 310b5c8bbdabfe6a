# Rooms and corridors (an indoor map, 40x40, rooms of 8 cells joined by 2-cell doors): walls
# make the straight-line distance misleading, so the obstacle-blind dispatcher pays for it.
env_id: uav_dispatch/Dispatch-v0
description: rooms-and-doors field where walls mislead straight-line dispatch, 6 UAVs
kwargs:
  n_uavs: 6
  speeds: 1.5
  bases: random
  after_service: return
  field:
    kind: rooms
    params: {height: 40, width: 40, room_size: 8, door_width: 2, extra_doors: 0.1}
    seed: 0
  incidents:
    rate: 0.15
    n_incidents: 150
    service_time: 2.0
    service_distribution: exponential
