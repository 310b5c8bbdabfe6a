default:
  algo: ppo
  algo: dqn
  scenario: tiny
