env_id: uav_dispatch/Dispatch-v9
kwargs: {n_uavs: 2}
