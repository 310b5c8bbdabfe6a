env_id: uav_dispatch/Dispatch-v0
kwargs:
	n_uavs: 3
