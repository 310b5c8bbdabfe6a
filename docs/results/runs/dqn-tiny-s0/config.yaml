algo: dqn
env_id: uav_dispatch/Dispatch-v0
scenario: configs/tiny.yaml
env_kwargs:
  n_uavs: 2
  speeds: [1.0, 1.5]
  field:
    kind: uniform
    params: {height: 8, width: 8, n_obstacles: 8}
    seed: 0
  incidents: {rate: 0.3, n_incidents: 10, service_time: 0.5}
  reward_scale: 0.1
  drop_penalty: 10.0
n_timesteps: 100000
policy: MlpPolicy
n_envs: 1
vec_env: dummy
seed: 0
eval_freq: 10000
n_eval_episodes: 20
save_freq: 50000
hyperparams:
  learning_rate: 0.0005
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.95
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.2
  exploration_final_eps: 0.02
  policy_kwargs:
    net_arch: [64, 64]
config_path: configs/train/dqn.yml
blocks: [default]
