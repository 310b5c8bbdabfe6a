default: ppo
