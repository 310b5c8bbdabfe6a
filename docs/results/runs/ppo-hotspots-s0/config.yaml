algo: ppo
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
n_timesteps: 600000
policy: MlpPolicy
n_envs: 4
vec_env: dummy
seed: 0
eval_freq: 50000
n_eval_episodes: 20
save_freq: 200000
hyperparams:
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
config_path: configs/train/ppo.yml
blocks: [default, hotspots]
