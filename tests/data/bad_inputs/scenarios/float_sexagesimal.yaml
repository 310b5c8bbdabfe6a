# YAML 1.1 reads 190:20:30.15 as 685230.15.
env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {rate: 190:20:30.15}
