# PPO (stable-baselines3) on uav_dispatch/Dispatch-v0, rl-baselines3-zoo style: blocks keyed
# by env id or scenario name (the scenario file's stem) merge over `default:` in that order.
# Run keys (algo, scenario, env_id, env_kwargs, n_timesteps, policy, n_envs, vec_env, seed,
# eval_freq, n_eval_episodes, save_freq) configure the run; every other key is a PPO
# constructor argument. See uav_dispatch/tools/training/config.py.
#
#   uav-dispatch train --config configs/train/ppo.yml --scenario hotspots
default:
  algo: ppo
  scenario: tiny                    # a shipped scenario or a file beside this one; --scenario replaces it
  # Rewards scaled by 0.1 (drop penalty 100 -> 10) so the value targets stay O(10); the
  # observation and action spaces are unchanged, so models evaluate on the plain scenario.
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
# Berlin (256x256 street map, 20 UAVs, incidents at 2,000 demand sites): response times are
# about five times those of hotspots (oracle about 47), so rewards are scaled by 0.005 (drop
# penalty 100 -> 0.5, the env's ratio) and gamma is 0.95, so the value targets stay O(10)
# (with 0.02 and gamma 0.98, targets of several hundred, 1 M steps barely moved the policy:
# training return -1,709 -> -1,602 per episode, the oracle's about -190). The native batched env
# (DispatchVectorEnv on the site trees) steps 16 episodes per numba call.
#   python baselines/berlin_ppo.py   (docs/results/berlin/)
berlin:
  env_kwargs: {reward_scale: 0.005, drop_penalty: 0.5}
  n_timesteps: 3000000
  n_envs: 16
  vec: native
  n_steps: 256
  batch_size: 512
  eval_freq: 50000
  n_eval_episodes: 10
  save_freq: 500000
  gamma: 0.95
