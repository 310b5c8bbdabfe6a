env_id: uav_dispatch/Dispatch-v0
kwargs:
  field: {kind: city, params: {height: 200000, width: 200000}}
