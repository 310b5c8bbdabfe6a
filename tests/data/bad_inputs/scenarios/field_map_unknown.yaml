env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: map, map: Atlantis}
