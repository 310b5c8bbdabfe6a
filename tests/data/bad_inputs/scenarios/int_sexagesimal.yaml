# YAML 1.1 reads 1:30 as 90; YAML 1.2 (and this package) as a string.
env_id: uav_dispatch/Dispatch-v0
kwargs:
  n_uavs: 1:30
