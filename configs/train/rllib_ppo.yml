# PPO (Ray RLlib) on uav_dispatch/Dispatch-v0 with action masking (the logits of UAVs that
# cannot reach the incident are masked with info["action_mask"]): `uav-dispatch train
# --backend rllib --config configs/train/rllib_ppo.yml`. Blocks as in ppo.yml (default, then
# the env id's, then the scenario's); run keys at the top level, RLlib's PPOConfig.training
# keywords under training:, DefaultModelConfig fields under model:. The hyperparameters are
# ppo.yml's (4 envs x 256 steps per update, 10 epochs of minibatches of 256).
# See uav_dispatch/tools/training/rllib_backend.py.
default:
  algo: ppo
  scenario: tiny
  env_kwargs: {reward_scale: 0.1, drop_penalty: 10.0}
  n_timesteps: 100000
  seed: 0
  num_env_runners: 0            # sampling processes (--env-runners); 0: in the driver
  num_envs_per_env_runner: 4
  save_freq: 50000
  n_eval_episodes: 20
  training:
    lr: 3.0e-4
    gamma: 0.95
    lambda_: 0.95
    clip_param: 0.2
    entropy_coeff: 0.01
    train_batch_size_per_learner: 1024
    minibatch_size: 256
    num_epochs: 10
  model:
    fcnet_hiddens: [64, 64]
    fcnet_activation: tanh
    vf_share_layers: false
paper_10x10:
  n_timesteps: 300000
  save_freq: 100000
