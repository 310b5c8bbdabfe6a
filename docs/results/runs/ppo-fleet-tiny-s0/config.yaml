algo: ppo
env_id: uav_dispatch/Fleet-v0
scenario: configs/fleet/tiny.yaml
env_kwargs:
  n_uavs: 2
  speeds: [1.0, 1.5]
  field:
    kind: uniform
    params: {height: 8, width: 8, n_obstacles: 8}
    seed: 0
  incidents: {rate: 0.5, n_incidents: 6, service_time: 0.5}
  max_cycles: 200
n_timesteps: 1000000
policy: MlpPolicy
n_envs: 4
vec_env: dummy
seed: 0
eval_freq: 20000
n_eval_episodes: 10
save_freq: 100000
hyperparams:
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: lin_3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
config_path: configs/train/ppo_fleet.yml
blocks: [default]
