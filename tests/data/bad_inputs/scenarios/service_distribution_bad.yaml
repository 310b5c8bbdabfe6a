env_id: uav_dispatch/Dispatch-v0
kwargs:
  incidents: {service_distribution: gamma}
