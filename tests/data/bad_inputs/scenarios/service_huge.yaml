env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {service_time: 1.0e+300}
