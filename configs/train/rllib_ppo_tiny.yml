# Two RLlib PPO iterations of 256 steps on the tiny scenario (tests and CI, seconds), with a
# checkpoint after each; otherwise rllib_ppo.yml.
default:
  algo: ppo
  scenario: tiny
  env_kwargs: {reward_scale: 0.1, drop_penalty: 10.0}
  n_timesteps: 512
  seed: 0
  num_env_runners: 0
  num_envs_per_env_runner: 1
  save_freq: 256
  n_eval_episodes: 5
  training:
    lr: 3.0e-4
    gamma: 0.95
    lambda_: 0.95
    train_batch_size_per_learner: 256
    minibatch_size: 64
    num_epochs: 2
  model:
    fcnet_hiddens: [16, 16]
    fcnet_activation: tanh
