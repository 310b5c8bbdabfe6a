# DQN (stable-baselines3) on uav_dispatch/Dispatch-v0 (Discrete(K) actions). Same format as
# ppo.yml; checkpoints also save the replay buffer, so a resumed run keeps it.
default:
  algo: dqn
  scenario: tiny
  env_kwargs: {reward_scale: 0.1, drop_penalty: 10.0}
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 1
  vec_env: dummy
  eval_freq: 10000
  n_eval_episodes: 20
  save_freq: 50000
  learning_rate: 5.0e-4
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.95
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.2
  exploration_final_eps: 0.02
  policy_kwargs: {net_arch: [64, 64]}
paper_10x10:
  n_timesteps: 300000
  eval_freq: 25000
  save_freq: 100000
hotspots:
  n_timesteps: 400000
  buffer_size: 100000
  eval_freq: 50000
  save_freq: 200000
  gamma: 0.98
