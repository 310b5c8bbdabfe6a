# MaskablePPO (sb3-contrib) on uav_dispatch/Dispatch-v0: PPO that samples only UAVs that can
# reach the incident (the env's action_masks(), i.e. info["action_mask"]). Same format and
# hyperparameters as ppo.yml; see baselines/train_config.py.
default:
  algo: maskable_ppo
  scenario: tiny
  env_kwargs: {reward_scale: 0.1, drop_penalty: 10.0}
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 4
  vec_env: dummy
  eval_freq: 10000
  n_eval_episodes: 20
  save_freq: 50000
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3.0e-4
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}
paper_10x10:
  n_timesteps: 300000
  eval_freq: 25000
  save_freq: 100000
hotspots:
  n_timesteps: 600000
  n_steps: 512
  eval_freq: 50000
  save_freq: 200000
  gamma: 0.98
