# YAML 1.1 reads 0b11 as 3.
env_id: uav_dispatch/Dispatch-v0
kwargs:
  n_uavs: 0b11
