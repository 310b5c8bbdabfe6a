algo: dqn
env_id: uav_dispatch/Dispatch-v0
scenario: configs/hotspots.yaml
env_kwargs:
  n_uavs: 5
  speeds: 1.0
  bases:
  - [5, 5]
  - [5, 24]
  - [15, 15]
  - [24, 5]
  - [24, 24]
  after_service: return
  field:
    kind: clustered
    params: {height: 30, width: 30, n_obstacles: 90}
    seed: 2
  incidents:
    rate: 0.35
    n_incidents: 150
    service_time: 1.0
    hotspots:
    - cell: [6, 6]
      radius: 4.0
      weight: 25.0
    background_weight: 1.0
  reward_scale: 0.1
  drop_penalty: 10.0
n_timesteps: 400000
policy: MlpPolicy
n_envs: 1
vec_env: dummy
seed: 0
eval_freq: 50000
n_eval_episodes: 20
save_freq: 200000
hyperparams:
  learning_rate: 0.0005
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.98
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.2
  exploration_final_eps: 0.02
  policy_kwargs:
    net_arch: [64, 64]
config_path: configs/train/dqn.yml
blocks: [default, hotspots]
