default:
  algo: ppo
  scenario: [tiny
