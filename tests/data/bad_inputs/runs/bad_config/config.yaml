algo: ppo
blocks: [default
