"""Training: stable-baselines3 runs from rl-zoo style YAML (``uav-dispatch train``) and their
reports against the baselines (``uav-dispatch report``)."""
