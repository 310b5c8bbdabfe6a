default:
  algo: a2c
  scenario: tiny
