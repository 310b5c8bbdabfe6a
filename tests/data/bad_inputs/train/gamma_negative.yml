default:
  algo: ppo
  scenario: tiny
  n_timesteps: 64
  n_steps: 32
  batch_size: 32
  gamma: -0.5
