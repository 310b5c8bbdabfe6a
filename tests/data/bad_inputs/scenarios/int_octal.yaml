# YAML 1.1 reads 010 as 8 (octal); YAML 1.2 (and this package) as a string.
env_id: uav_dispatch/Dispatch-v0
kwargs:
  n_uavs: 010
