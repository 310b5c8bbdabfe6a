algo: dqn
env_id: uav_dispatch/Dispatch-v0
scenario: configs/paper_10x10.yaml
env_kwargs:
  n_uavs: 3
  speeds: 1.0
  bases: random
  after_service: return
  field:
    kind: uniform
    params: {height: 10, width: 10, n_obstacles: 20}
    seed: 0
  incidents: {rate: 0.2, n_incidents: 50, service_time: 1.0}
  reward_scale: 0.1
  drop_penalty: 10.0
n_timesteps: 300000
policy: MlpPolicy
n_envs: 1
vec_env: dummy
seed: 0
eval_freq: 25000
n_eval_episodes: 20
save_freq: 100000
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
blocks: [default, paper_10x10]
