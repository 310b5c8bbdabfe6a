# A 32x32 city with streets, 6 UAVs steering by 16 discrete headings, with a minimum
# separation of half a cell between UAVs (conflicts are penalised).
env_id: uav_dispatch/Fleet-v0
description: 32x32 city field, 6 UAVs, Discrete(17) headings, separation 0.5
kwargs:
  n_uavs: 6
  speeds: 1.0
  field:
    kind: city
    params: {height: 32, width: 32}
    seed: 3
  incidents: {rate: 0.3, n_incidents: 40, service_time: 1.0}
  action_type: discrete
  arrival_radius: 0.4
  min_separation: 0.5
  max_cycles: 800
