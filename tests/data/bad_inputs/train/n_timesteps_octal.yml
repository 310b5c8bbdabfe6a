default:
  algo: ppo
  scenario: tiny
  n_timesteps: 0100
  n_steps: 32
  batch_size: 32
