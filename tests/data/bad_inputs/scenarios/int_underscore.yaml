# YAML 1.1 reads 1_0 as 10.
env_id: uav_dispatch/Dispatch-v0
kwargs:
  n_uavs: 1_0
