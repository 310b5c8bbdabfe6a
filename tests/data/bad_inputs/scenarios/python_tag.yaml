env_id: uav_dispatch/Dispatch-v0
kwargs: !!python/object/apply:os.system ["echo hi"]
