# A new 20x20 rooms field every episode, incidents concentrated in two hotspots; UAVs stay
# where they served instead of returning to base.
env_id: uav_dispatch/Fleet-v0
description: regenerated 20x20 rooms field, 4 UAVs, two incident hotspots, stay after service
kwargs:
  n_uavs: 4
  speeds: [1.0, 1.0, 1.5, 1.5]
  after_service: stay
  field:
    kind: rooms
    params: {height: 20, width: 20}
    regenerate: true
  incidents:
    rate: 0.4
    n_incidents: 30
    hotspots:
      - {cell: [4, 4], radius: 3.0, weight: 20.0}
      - {cell: [15, 15], radius: 3.0, weight: 20.0}
  max_cycles: 600
