# PPO (Ray RLlib) on the PettingZoo fleet env through RLlib's ParallelPettingZooEnv: every UAV
# maps to the one module "shared" (parameter sharing, as ppo_fleet.yml). Steps are env steps
# (each moves every UAV). Hyperparameters as ppo_fleet.yml; format as rllib_ppo.yml.
default:
  algo: ppo
  scenario: fleet/tiny
  n_timesteps: 500000
  seed: 0
  num_env_runners: 0
  num_envs_per_env_runner: 4
  save_freq: 100000
  n_eval_episodes: 10
  training:
    lr: 3.0e-4
    gamma: 0.99
    lambda_: 0.95
    clip_param: 0.2
    entropy_coeff: 0.0
    train_batch_size_per_learner: 1024
    minibatch_size: 512
    num_epochs: 10
  model:
    fcnet_hiddens: [64, 64]
    fcnet_activation: tanh
    vf_share_layers: false
