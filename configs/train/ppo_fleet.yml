# PPO with parameter sharing on the PettingZoo fleet env (uav_dispatch/Fleet-v0): SuperSuit's
# pettingzoo_env_to_vec_env_v1 makes each agent a slot of a vector env, concat_vec_envs_v1
# stacks n_envs copies of the fleet; one policy flies every UAV. Steps count agent-steps.
# Keep gamma equal to the env's shaping gamma (0.99 by default). Format as ppo.yml.
default:
  algo: ppo
  scenario: fleet/tiny
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 4
  vec_env: dummy
  eval_freq: 20000
  n_eval_episodes: 10
  save_freq: 100000
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: lin_3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  # A smaller initial action noise (std e^-1 instead of 1): with the default, the stochastic
  # policy reached the oracle's training return but its deterministic (mean) action left
  # 18 of 120 evaluation incidents unserved after 1M steps; with -1, 6 of 120.
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -1.0}
