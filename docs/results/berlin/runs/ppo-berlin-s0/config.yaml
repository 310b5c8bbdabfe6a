algo: ppo
env_id: uav_dispatch/Dispatch-v0
scenario: /work/wt-23/uav_dispatch/scenarios/berlin.yaml
env_kwargs:
  n_uavs: 20
  speeds: 1.0
  bases:
  - [128, 128]
  - [0, 0]
  - [0, 255]
  - [255, 0]
  - [255, 255]
  - [1, 127]
  - [127, 1]
  - [127, 255]
  - [255, 127]
  - [64, 191]
  - [191, 192]
  - [191, 63]
  - [63, 63]
  - [0, 191]
  - [255, 191]
  - [65, 126]
  - [126, 65]
  - [0, 64]
  - [63, 254]
  - [64, 0]
  after_service: return
  field: {kind: map, map: Berlin_1_256, oracle_cache: default}
  incidents:
    rate: 0.15
    n_incidents: 200
    service_time: 2.0
    sites: {count: 2000, seed: 0, weights: hotspots}
  reward_scale: 0.005
  drop_penalty: 0.5
n_timesteps: 3000000
policy: MlpPolicy
n_envs: 16
vec_env: dummy
seed: 0
eval_freq: 50000
n_eval_episodes: 10
save_freq: 500000
hyperparams:
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: lin_3.0e-4
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
config_path: configs/train/ppo.yml
blocks: [default, berlin]
vec: native
