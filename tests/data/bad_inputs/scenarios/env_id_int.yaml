env_id: 7
kwargs: {n_uavs: 2}
