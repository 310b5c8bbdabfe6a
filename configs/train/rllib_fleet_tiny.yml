# Two RLlib PPO iterations of 200 env steps on the tiny fleet scenario (tests and CI), with
# a checkpoint after each; otherwise rllib_fleet_ppo.yml.
default:
  algo: ppo
  scenario: fleet/tiny
  n_timesteps: 400
  seed: 0
  num_env_runners: 0
  num_envs_per_env_runner: 1
  save_freq: 200
  n_eval_episodes: 5
  training:
    gamma: 0.99
    train_batch_size_per_learner: 200
    minibatch_size: 100
    num_epochs: 2
  model:
    fcnet_hiddens: [16, 16]
    fcnet_activation: tanh
