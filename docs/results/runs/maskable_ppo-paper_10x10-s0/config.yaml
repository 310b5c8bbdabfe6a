algo: maskable_ppo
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
n_envs: 4
vec_env: dummy
seed: 0
eval_freq: 25000
n_eval_episodes: 20
save_freq: 100000
hyperparams:
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3.0e-4
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
config_path: configs/train/maskable_ppo.yml
blocks: [default, paper_10x10]
