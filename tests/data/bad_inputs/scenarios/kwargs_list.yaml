env_id: uav_dispatch/Dispatch-v0
kwargs: [1, 2]
