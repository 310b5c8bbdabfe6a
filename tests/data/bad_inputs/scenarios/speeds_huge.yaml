# The time-resolution check must blame speeds, not the incident rate.
env_id: uav_dispatch/Dispatch-v0
kwargs:
  speeds: 1e308
