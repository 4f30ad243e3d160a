# PPO, 3 robots, cluttered (three obstacles, goal 9 m away), nominal load.
# Curriculum: open field first (until 90 % eval success or 600k steps), then cluttered.
# `cabletow train --config configs/train/cluttered.yaml`; steps are agent steps (env steps x 3).
name: cluttered
env:
  scenario: cluttered
  n_robots: 3
  load: nominal
curriculum:
  - {scenario: open_field, until_step: 600000, until_success: 0.9}
  - {scenario: cluttered}
ppo:
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
train:
  total_timesteps: 6000000
  n_copies: 4
  n_processes: 1
  checkpoint_every: 100000
  eval_every: 300000
  eval_episodes: 3
